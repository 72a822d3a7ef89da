# @package _global_
# Local parallel jobs (hydra-joblib-launcher, loky processes). Workers are reused between jobs:
# each job sets its own torch threads and seeds (lfd_torch.eval.pipeline.setup_job).
defaults:
  - override /hydra/launcher: joblib
hydra:
  launcher:
    n_jobs: 2
    backend: loky
    prefer: processes
    verbose: 0
