# @package _global_
# Quick variant of two_phase_vs_tpgmm_v2 (PCB task v2): the two-phase framework and the three single
# TP-GMM baselines, one demonstration set (9 demos), 9 retrieval + 5 novel initial + 5 novel goal
# episodes; ends with the comparison table and plots (add method=two_phase,two_phase_k8_5,tpgmm_k8,
# tpgmm_k13,tpgmm_bic for the paper's K = 8 / 5 too).
defaults:
  - override /env: pcb_insertion_v2
  - override /eval: quick
  - override /launcher: joblib

name: two_phase_vs_tpgmm_v2_quick

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: two_phase,tpgmm_k8,tpgmm_k13,tpgmm_bic
      seed: 0
