# @package _global_
# Seed 003 in simulation: SAC (Table 1 settings) against the pure impedance baseline on the peg-in-hole
# (lfd_torch/PegInHole-v0), 5 seeds; SAC trains 135 episodes per seed (as in the paper), then both are
# evaluated at initial angular errors of 0-6 deg, 20 episodes per angle, with the +-0.1 mm lateral start
# noise of sec. 5.1. Every 10 training episodes SAC is evaluated on 5 starts from the training
# distribution (peg_start). `python experiments/run.py experiment=sac_peg` runs the sweep (joblib, 2
# jobs); each job resumes from its last checkpoint when the command is run again.
defaults:
  - override /env: peg_in_hole
  - override /launcher: joblib

name: sac_peg

dataset:
  source: none              # SAC learns from scratch; the baseline has nothing to learn

budget:
  episodes: 135             # training episodes per seed (seed 003 Fig. 6)

eval:
  conditions: [angular_error]
  plot_episodes: 7             # the first episode of each angle (plots)
  condition_params:
    angular_error:
      angles_deg: [0, 1, 2, 3, 4, 5, 6]
      episodes_per_angle: 20
      lateral_error: 0.0001   # +-0.1 mm (sec. 5.1)
  periodic:
    condition: peg_start
    every: 10
    params:
      n_episodes: 5

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: sac,impedance
      seed: range(5)
