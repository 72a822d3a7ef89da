# @package _global_
# The TP-GMM corrections where corrections matter: demonstrations taught on the 2 mm prototype
# receptacle (InsertRotate-v0), the cell's production receptacle with 0.5 mm clearance
# (env=insert_rotate_tight, lfd_torch/InsertRotateTight-v0). Demonstration sets (5 demos each) x 4
# methods: the corrected target-frame TP-GMM with the default operator and with a precise one
# (method tpgmm_corrections_precise), the uncorrected TP-GMM, and the joint-space method
# (corrections_std, default operator) for reference; 10 sets. Training at the demonstrated receptacle pose,
# then 10 starts there and 50 novel receptacle poses (insert_rotate_novel_target: +-3 cm, +-30 deg).
# One job per (seed, method), resumable (rerun the same command).
defaults:
  - override /env: insert_rotate_tight
  - override /dataset: insert_rotate_teacher
  - override /method: tpgmm_corrections
  - override /launcher: joblib

name: corrections_tpgmm_tight

eval:
  conditions: [insert_rotate_start, insert_rotate_novel_target]
  plot_episodes: 3
  progress: false
  condition_params:
    insert_rotate_start:
      n_episodes: 10
    insert_rotate_novel_target:
      n_episodes: 50

hydra:
  mode: MULTIRUN
  launcher:
    n_jobs: 1
  sweeper:
    params:
      seed: range(0,10)       # seed-major: an interrupted sweep has whole demonstration sets
      method: tpgmm_corrections,tpgmm_corrections_precise,tpgmm_no_correction,corrections_std
  callbacks:
    corrections_report:
      _target_: lfd_torch.policies.corrections_report.CorrectionsReportOnMultirunEnd
