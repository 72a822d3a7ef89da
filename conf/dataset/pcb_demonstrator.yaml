# 9 demonstrations per set from the scripted kinesthetic teacher (seed 000: 9), written to
# <run dir>/dataset as LeRobot v3.0 and read back.
source: demonstrator
n_demos: 9
fps: 100.0
seed_stride: 1000         # run seed s -> demonstrator seeds s*1000 .. s*1000+8
randomize_goal: false
hold_after_success: false
path: null
repo_id: local/pcb_insertion
require_success: true
