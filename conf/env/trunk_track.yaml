# Seed 004's experiment 2 (lfd_torch/TrunkTrack-v0): the trunk's EE follows a moving cup for 10 s
# (the episode's time limit); success: mean position tracking error <= 2 cm.
task: trunk_track
env_id: lfd_torch/TrunkTrack-v0
robot: trunk
policy_rate: 50.0
max_episode_time: 10.0
force_limit: 60.0
abort_on_collision: false
settle_time: 0.0
task_kwargs: {}
