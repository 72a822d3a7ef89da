# Seed 004's trunk (lfd_torch/TrunkReach-v0): a BHA-like continuum trunk, 3 segments x 3 tendon
# "air chambers", point to point between two task frames. Physics 500 Hz, policy and task-space
# controller 50 Hz; success within 1 cm and 5 deg of the goal frame at the end (lfd_torch.sim.trunk.env).
task: trunk_reach
env_id: lfd_torch/TrunkReach-v0
robot: trunk
policy_rate: 50.0
max_episode_time: 15.0
force_limit: 60.0
abort_on_collision: false   # the trunk has no contacts
settle_time: 0.0            # the method's plan ends with its own hold
task_kwargs: {}
