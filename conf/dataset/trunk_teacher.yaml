# Kinesthetic demonstrations on the trunk (lfd_torch.sim.trunk.teacher): the scripted hand moves the
# EE with the compliance mode on; 8 point-to-point demonstrations (seed 004 experiment 1) with start /
# goal frames drawn around the nominal ones (randomize_goal), written as LeRobot v3.0 and read back.
source: demonstrator
n_demos: 8
fps: 50.0
seed_stride: 1000
randomize_goal: true
hold_after_success: false
path: null
repo_id: local/trunk_reach
require_success: true
