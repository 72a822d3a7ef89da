# Seed 000's PCB insertion (lfd_torch/PCBInsertion-v0): Panda, Cartesian impedance at 1 kHz.
task: pcb_insertion
env_id: lfd_torch/PCBInsertion-v0
robot: panda
policy_rate: 100.0        # one Policy.act per 10 ms (physics + controller at 1 kHz inside)
max_episode_time: 30.0
force_limit: 60.0
abort_on_collision: false # unexpected contacts are logged and fail the episode
settle_time: 0.5
task_kwargs:
  clearance: 0.0005       # seed 000: 0.5 mm
