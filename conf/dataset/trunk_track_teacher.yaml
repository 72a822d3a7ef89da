# 6 tracking demonstrations (seed 004 experiment 2): the hand follows a randomly moving cup.
source: demonstrator
n_demos: 6
fps: 50.0
seed_stride: 1000
randomize_goal: true
hold_after_success: false
path: null
repo_id: local/trunk_track
require_success: true
