# @package _global_
# Quick variant of ddpg_snap_fit: 2 seeds, 24 DDPG training episodes each (OU noise, parameter noise
# from episode 12 by the switch's episode cap), then evaluated on 4 starts of the training
# distribution and at Table 1's three base positions (2 episodes each); a periodic evaluation of 2
# starts every 12 training episodes. A few minutes on 2 cores; ends with the comparison table, the
# learning curves and each run's exploration and episode-trace plots. It checks the path, not the
# method: 24 episodes do not train the skill.
defaults:
  - override /env: snap_fit
  - override /method: ddpg
  - override /launcher: joblib

name: ddpg_snap_fit_quick

dataset:
  source: none

budget:
  episodes: 24

method:
  params:
    config:
      switch_max_episodes: 12

eval:
  conditions: [snap_start, snap_positions]
  plot_episodes: 3
  condition_params:
    snap_start:
      n_episodes: 4
    snap_positions:
      episodes_per_position: 2
  periodic:
    condition: snap_start
    every: 12
    params:
      n_episodes: 2

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: ddpg
      seed: 0,1
