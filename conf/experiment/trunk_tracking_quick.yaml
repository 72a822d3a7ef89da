# @package _global_
# Seed 004 experiment 2, quick: 6 tracking demonstrations (the hand follows a randomly moving cup),
# time-invariant TP-GMM with the cup position as input (D = 10), quaternion-matrix and tangent forms,
# the 6 demonstrated cup trajectories + 5 new ones; Fig. 3-like plots and tracking errors over time.
defaults:
  - override /env: trunk_track
  - override /dataset: trunk_track_teacher
  - override /launcher: joblib

name: trunk_tracking_quick

eval:
  conditions: [trunk_retrieval, trunk_novel]
  plot_episodes: 3
  condition_params:
    trunk_novel:
      n_episodes: 5

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 1
  sweeper:
    params:
      method: trunk_track_quaternion,trunk_track_tangent
      seed: 0
