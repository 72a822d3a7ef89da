# @package _global_
# Seed 000 Tables 1-2 in simulation on PCB task v2 (frozen, `env=pcb_insertion_v2`): the two-phase
# framework (K by BIC, and with the paper's K = 8 / 5) vs single alpha-TP-GMR (K = 8, 13, BIC),
# 5 demonstration sets (seeds), 9 retrieval + 50 novel initial + 50 novel goal poses each.
# `python experiments/run.py experiment=two_phase_vs_tpgmm_v2` runs the whole sweep (joblib, 2 jobs)
# and writes outputs/two_phase_vs_tpgmm_v2/multirun/comparison.{md,csv}.
defaults:
  - override /env: pcb_insertion_v2
  - override /eval: full
  - override /launcher: joblib

name: two_phase_vs_tpgmm_v2

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: two_phase,two_phase_k8_5,tpgmm_k8,tpgmm_k13,tpgmm_bic
      seed: range(5)
