# Seed 001's insert-and-rotate task (lfd_torch/InsertRotate-v0): a lug into an L-shaped bayonet slot
# (2 mm clearance per direction), then rotated 30 deg to lock; Panda in joint impedance (joint target
# actions at 50 Hz, physics 1 kHz); contacts allowed by phase, the first unexpected collision aborts.
task: insert_rotate
env_id: lfd_torch/InsertRotate-v0
robot: panda
policy_rate: 50.0
max_episode_time: 15.0
force_limit: 40.0
abort_on_collision: true   # seed 001: the robot aborts at an unexpected collision and keeps its pose
settle_time: 0.5
task_kwargs: {}
