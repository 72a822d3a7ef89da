# @package _global_
# Quick variant of corrections_tpgmm_insert_rotate: 2 demonstration sets (5 demos each) x 4 methods
# (the corrected target-frame TP-GMM, the uncorrected one, and the joint-space method with each
# reading of eq. 8's sigma_x); training at the demonstrated receptacle pose, then 5 starts there and
# 50 novel receptacle poses (insert_rotate_novel_target: +-3 cm, +-30 deg) each.
defaults:
  - override /env: insert_rotate
  - override /dataset: insert_rotate_teacher
  - override /method: tpgmm_corrections
  - override /launcher: joblib

name: corrections_tpgmm_insert_rotate_quick

eval:
  conditions: [insert_rotate_start, insert_rotate_novel_target]
  plot_episodes: 3
  progress: false
  condition_params:
    insert_rotate_start:
      n_episodes: 5
    insert_rotate_novel_target:
      n_episodes: 50

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: tpgmm_corrections,tpgmm_no_correction,corrections,corrections_std
      seed: 0,1
  callbacks:
    corrections_report:
      _target_: lfd_torch.policies.corrections_report.CorrectionsReportOnMultirunEnd
