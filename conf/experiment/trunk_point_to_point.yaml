# @package _global_
# Seed 004 experiment 1: 5 sets of 8 kinesthetic demonstrations on the trunk, the
# quaternion-matrix and the tangent-space TP-GMM, 8 retrieval + 50 novel start / goal episodes each.
# Resumable: rerun the same command and finished jobs are skipped.
defaults:
  - override /env: trunk_reach
  - override /dataset: trunk_teacher
  - override /launcher: joblib

name: trunk_point_to_point

eval:
  conditions: [trunk_retrieval, trunk_novel]
  plot_episodes: 3
  condition_params:
    trunk_novel:
      n_episodes: 50

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 1
  sweeper:
    params:
      method: trunk_quaternion,trunk_quaternion_outputs,trunk_tangent
      seed: range(5)
