# @package _global_
# Seed 002 in simulation: DDPG pose adjustment on the snap-fit, M = 1200 training episodes per seed
# (sec. IV-C), 5 seeds (the paper ran one), trained at the nominal base position, then evaluated on
# 200 starts of the training distribution and at Table 1's three base positions (200 episodes each;
# the paper ran 1000). Every 50 training episodes 10 starts of the training distribution are
# evaluated. Not run yet (see the README); one seed per job, resumable:
#   python experiments/run.py experiment=ddpg_snap_fit 'hydra.sweeper.params.seed=3'
defaults:
  - override /env: snap_fit
  - override /method: ddpg
  - override /launcher: joblib

name: ddpg_snap_fit

dataset:
  source: none

budget:
  episodes: 1200

eval:
  conditions: [snap_start, snap_positions]
  plot_episodes: 3
  condition_params:
    snap_start:
      n_episodes: 200
    snap_positions:
      episodes_per_position: 200
  periodic:
    condition: snap_start
    every: 50
    params:
      n_episodes: 10

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: ddpg
      seed: range(5)
