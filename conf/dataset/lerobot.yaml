# An existing LeRobot v3.0 dataset directory: `dataset=lerobot dataset.path=/path/to/dataset`
source: lerobot
n_demos: 9
fps: 100.0
seed_stride: 1000
randomize_goal: false
hold_after_success: false
path: ???
repo_id: local/pcb_insertion
require_success: true
