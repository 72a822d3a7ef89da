# @package _global_
# Slurm cluster via hydra-submitit-launcher: one array job, one task per (method, seed).
# Set the partition (and account / qos through additional_parameters) for your cluster:
#   python experiments/run.py -m experiment=two_phase_vs_tpgmm launcher=slurm hydra.launcher.partition=cpu
defaults:
  - override /hydra/launcher: submitit_slurm
hydra:
  launcher:
    timeout_min: 120
    cpus_per_task: 1
    tasks_per_node: 1
    nodes: 1
    mem_gb: 4
    gpus_per_node: null
    partition: null
    array_parallelism: 64
    setup: []               # e.g. ["source .venv/bin/activate"]
    additional_parameters: {}
