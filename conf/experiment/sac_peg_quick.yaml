# @package _global_
# Quick variant of sac_peg: 2 seeds, 12 SAC training episodes each, evaluated (with the impedance
# baseline) at 0, 3 and 6 deg initial angular error, 2 episodes per angle; a periodic evaluation of 2
# starts every 6 training episodes. A few minutes on 2 cores; ends with the comparison table, the
# learning curves and each run's critic-loss and episode-trace plots.
defaults:
  - override /env: peg_in_hole
  - override /launcher: joblib

name: sac_peg_quick

dataset:
  source: none

budget:
  episodes: 12

eval:
  conditions: [angular_error]
  plot_episodes: 3             # the first episode of each angle (plots)
  condition_params:
    angular_error:
      angles_deg: [0, 3, 6]
      episodes_per_angle: 2
      lateral_error: 0.0001
  periodic:
    condition: peg_start
    every: 6
    params:
      n_episodes: 2

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: sac,impedance
      seed: 0,1
