# @package _global_
# The ddpg_snap_fit study (seed 002 on lfd_torch/SnapFit-v0, same conditions and evaluation) with the
# method variant conf/method/ddpg_demo.yaml (the paper's DDPG settings plus 100 demonstrations of the
# scripted resolved-rate teacher in a separate buffer and a Q-filtered BC term; README, "DDPG from
# demonstrations"). One seed per job, resumable:
#   python experiments/run.py experiment=ddpg_snap_fit_demo 'hydra.sweeper.params.seed=0'
defaults:
  - ddpg_snap_fit
  - _self_

name: ddpg_snap_fit_demo

hydra:
  sweeper:
    params:
      method: ddpg_demo
      seed: range(5)
