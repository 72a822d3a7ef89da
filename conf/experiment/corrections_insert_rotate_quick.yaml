# @package _global_
# Quick variant of corrections_insert_rotate: 2 demonstration sets (5 demos each) x 4 methods
# (corrections with each reading of eq. 8's sigma_x, re-demonstration, no correction); training until a collision-free episode (at most 8
# corrections), then 5 evaluation starts each. A few minutes on 2 cores; ends with the comparison
# table, the corrections report (corrections_report.md, corrections_until_success.png) and each run's
# joint-space / Cartesian plots (seed 001 Fig. 4, 6, 8).
defaults:
  - override /env: insert_rotate
  - override /dataset: insert_rotate_teacher
  - override /method: corrections
  - override /launcher: joblib

name: corrections_insert_rotate_quick

eval:
  conditions: [insert_rotate_start]
  plot_episodes: 3
  progress: false
  condition_params:
    insert_rotate_start:
      n_episodes: 5

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: corrections,corrections_std,redemonstration,no_correction
      seed: 0,1
  callbacks:
    corrections_report:
      _target_: lfd_torch.policies.corrections_report.CorrectionsReportOnMultirunEnd
