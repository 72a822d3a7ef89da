# @package _global_
# The ddpg_snap_fit study (seed 002 on lfd_torch/SnapFit-v0, same conditions and evaluation) with the
# method variant conf/method/ddpg_td3.yaml (the paper's DDPG settings plus TD3's corrections; the
# measured reason is in the README's DDPG section). One seed per job, resumable:
#   python experiments/run.py experiment=ddpg_snap_fit_td3 'hydra.sweeper.params.seed=0'
defaults:
  - ddpg_snap_fit
  - _self_

name: ddpg_snap_fit_td3

hydra:
  sweeper:
    params:
      method: ddpg_td3
      seed: range(5)
