# @package _global_
# Seed 003 sec. 5.2 (Fig. 6-7, Table 2) in simulation: model-accelerated SAC (method=sac_gp: GP
# lambda-return n = 4, lambda = 0.8, N = 3 imagined updates, GP refitted on the latest 400 real
# transitions after every episode) against plain SAC with the same Table 1 settings, 5 seeds, 135
# training episodes per seed; both evaluated at initial angular errors of 0-8 deg (Table 2's range), 20
# episodes per angle, +-0.1 mm lateral start noise (sec. 5.1); every 10 training episodes each is
# evaluated on 5 starts of the training distribution (peg_start).
# Success criterion, fixed before the first run: the training success rate reaches >= 0.9 over a
# 10-episode window; "episodes to criterion" is the last episode of the first such window (paper: 95
# plain against 65 accelerated). `python experiments/run.py experiment=sac_gp_peg` runs the sweep
# (joblib, 2 jobs); each job resumes from its last checkpoint when the command is run again;
# 'hydra.sweeper.params.seed=3' runs one seed.
defaults:
  - override /env: peg_in_hole
  - override /launcher: joblib

name: sac_gp_peg

dataset:
  source: none

budget:
  episodes: 135

eval:
  conditions: [angular_error]
  plot_episodes: 9
  condition_params:
    angular_error:
      angles_deg: [0, 1, 2, 3, 4, 5, 6, 7, 8]
      episodes_per_angle: 20
      lateral_error: 0.0001
  periodic:
    condition: peg_start
    every: 10
    params:
      n_episodes: 5

tags:
  - "criterion: training success rate >= 0.9 over a 10-episode window (episodes to criterion)"

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: sac_gp,sac
      seed: range(5)
