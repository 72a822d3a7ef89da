# Seed 001's insert-and-rotate task in the production receptacle (lfd_torch/InsertRotateTight-v0):
# the same lug, slot and platform as InsertRotate-v0 but 0.5 mm clearance per direction instead of
# the 2 mm prototype's. The roll-outs (training with corrections and evaluation) run here; the
# demonstrations are still taught on the 2 mm prototype, because record_demonstrations builds the
# teacher's env from `task` and `task_kwargs` (empty: InsertRotate-v0's 2 mm), never from env_id.
task: insert_rotate
env_id: lfd_torch/InsertRotateTight-v0
robot: panda
policy_rate: 50.0
max_episode_time: 15.0
force_limit: 40.0
abort_on_collision: true   # seed 001: the robot aborts at an unexpected collision and keeps its pose
settle_time: 0.5
task_kwargs: {}            # the demonstrations' env: the 2 mm prototype (do not put the clearance here)
