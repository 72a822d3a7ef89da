# @package _global_
# Quick variant of sac_gp_peg: model-accelerated SAC (method=sac_gp), plain SAC and the pure impedance
# baseline, 2 seeds, 12 training episodes per seed, evaluated at 0, 3 and 6 deg initial angular error
# (2 episodes per angle); a periodic evaluation of 2 starts every 6 training episodes. Minutes on 2
# cores; ends with the comparison table, the learning curves and each run's critic-loss and
# episode-trace plots. Far too short to compare training efficiency: it checks that the pipeline runs.
defaults:
  - override /env: peg_in_hole
  - override /launcher: joblib

name: sac_gp_peg_quick

dataset:
  source: none

budget:
  episodes: 12

eval:
  conditions: [angular_error]
  plot_episodes: 3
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

tags:
  - "criterion: training success rate >= 0.9 over a 10-episode window (episodes to criterion)"

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: sac_gp,sac,impedance
      seed: 0,1
