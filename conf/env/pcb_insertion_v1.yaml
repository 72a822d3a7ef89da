# PCB insertion task v1 (lfd_torch/PCBInsertion-v1, frozen; see lfd_torch/sim/tasks/pcb_insertion.py):
# the margins and lead-ins of a real fixture (bullet-nosed pins, chamfered lip, the slide 0.5 mm clear of
# the pins and the lip), an 8 mm/s Cartesian speed limit in the assembly zone for every method, and a
# teacher that keeps >= 0.5 mm from every feature while approaching (closer demonstrations are redone).
# Select it for any experiment with `env=pcb_insertion_v1`; `env=pcb_insertion` is v0.
task: pcb_insertion
env_id: lfd_torch/PCBInsertion-v1
robot: panda
policy_rate: 100.0        # one Policy.act per 10 ms (physics + controller at 1 kHz inside)
max_episode_time: 30.0
force_limit: 60.0
abort_on_collision: false # unexpected contacts are logged and fail the episode
settle_time: 0.5
task_kwargs:
  version: v1             # the demonstrator builds the same task version
  clearance: 0.0005       # seed 000: 0.5 mm (as v0)
