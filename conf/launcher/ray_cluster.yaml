# @package _global_
# hydra-ray-launcher on an existing Ray cluster (`ray start --head` on the head node, workers joined):
#   python experiments/run.py -m experiment=two_phase_vs_tpgmm launcher=ray_cluster
# (RAY_ADDRESS or hydra.launcher.ray.init.address=<head>:6379 picks the cluster).
defaults:
  - override /hydra/launcher: ray
hydra:
  launcher:
    ray:
      init:
        address: auto
      remote:
        num_cpus: 1
