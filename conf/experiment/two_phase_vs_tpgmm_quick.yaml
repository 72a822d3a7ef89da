# @package _global_
# Quick variant of two_phase_vs_tpgmm: all four methods, one demonstration set (9 demos), 9 retrieval +
# 5 novel initial + 5 novel goal episodes; under 5 minutes on 2 cores, ends with the comparison table and plots.
defaults:
  - override /env: pcb_insertion   # task v0 (the golden records); v1: two_phase_vs_tpgmm_v1*
  - override /eval: quick
  - override /launcher: joblib

name: two_phase_vs_tpgmm_quick

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: two_phase,tpgmm_k8,tpgmm_k13,tpgmm_bic
      seed: 0
