# PCB insertion task v2 (lfd_torch/PCBInsertion-v2, frozen; see lfd_torch/sim/tasks/pcb_insertion.py):
# v1's fixture, contact parameters and 8 mm/s assembly-zone speed limit; the teacher records its final
# press until the board has been seated for 0.5 s (v1's demonstrations end at the success threshold) and
# keeps the robot's links >= 0.5 mm from the fixed obstacles while approaching (closer demonstrations are
# redone). Select it for any experiment with `env=pcb_insertion_v2`.
task: pcb_insertion
env_id: lfd_torch/PCBInsertion-v2
robot: panda
policy_rate: 100.0        # one Policy.act per 10 ms (physics + controller at 1 kHz inside)
max_episode_time: 30.0
force_limit: 60.0
abort_on_collision: false # unexpected contacts are logged and fail the episode
settle_time: 0.5
task_kwargs:
  version: v2             # the demonstrator builds the same task version
  clearance: 0.0005       # seed 000: 0.5 mm (as v0, v1)
