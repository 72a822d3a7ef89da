# @package _global_
# Seed 004 experiment 1, quick: one set of 8 kinesthetic demonstrations on the trunk, the
# quaternion-matrix and the tangent-space TP-GMM, 8 retrieval + 10 novel start / goal episodes each.
# A few minutes on 2 cores; ends with the comparison table and Fig. 2-like plots (fig2_<condition>.png).
defaults:
  - override /env: trunk_reach
  - override /dataset: trunk_teacher
  - override /launcher: joblib

name: trunk_point_to_point_quick

eval:
  conditions: [trunk_retrieval, trunk_novel]
  plot_episodes: 3
  condition_params:
    trunk_novel:
      n_episodes: 10

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 1
  sweeper:
    params:
      method: trunk_quaternion,trunk_quaternion_outputs,trunk_tangent
      seed: 0
