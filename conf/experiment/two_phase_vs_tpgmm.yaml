# @package _global_
# Seed 000 Tables 1-2 in simulation: the two-phase framework vs single alpha-TP-GMR (K = 8, 13, BIC),
# 5 demonstration sets (seeds), retrieval + 50 novel initial + 50 novel goal poses each.
# `python experiments/run.py experiment=two_phase_vs_tpgmm` runs the whole sweep (joblib, 2 jobs)
# and writes outputs/two_phase_vs_tpgmm/multirun/comparison.{md,csv}.
defaults:
  - override /env: pcb_insertion   # task v0 (the golden records); v1: two_phase_vs_tpgmm_v1*
  - override /eval: full
  - override /launcher: joblib

name: two_phase_vs_tpgmm

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: two_phase,tpgmm_k8,tpgmm_k13,tpgmm_bic
      seed: range(5)
