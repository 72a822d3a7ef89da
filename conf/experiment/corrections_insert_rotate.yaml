# @package _global_
# Seed 001's corrections-until-success experiment: 20 demonstration sets (5 demos each) x 4 methods
# (corrections with each reading of eq. 8's sigma_x, re-demonstration, no correction), at most 8
# corrections / re-demonstrations per set, 10 evaluation starts per run. One job per (method, seed): resumable (rerun the same command).
defaults:
  - override /env: insert_rotate
  - override /dataset: insert_rotate_teacher
  - override /method: corrections
  - override /launcher: joblib

name: corrections_insert_rotate

eval:
  conditions: [insert_rotate_start]
  plot_episodes: 3
  progress: false
  condition_params:
    insert_rotate_start:
      n_episodes: 10

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      seed: range(0,20)        # seed-major: an interrupted sweep has whole demonstration sets
      method: corrections,corrections_std,redemonstration,no_correction
  callbacks:
    corrections_report:
      _target_: lfd_torch.policies.corrections_report.CorrectionsReportOnMultirunEnd
