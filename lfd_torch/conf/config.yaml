# Root config of experiments/run.py. Every key below `hydra` is checked against the structured
# schema lfd_torch.eval.config.ExperimentConfig (stored as `experiment_schema`): unknown keys and
# wrong types fail at composition, before anything runs.
defaults:
  - experiment_schema
  - _self_
  - env: pcb_insertion
  - dataset: pcb_demonstrator
  - method: two_phase
  - eval: full
  - runtime: default
  - paths: default
  - launcher: basic
  - experiment: null

name: default
seed: 0

hydra:
  run:
    # deterministic: rerunning the same (method, seed) resumes / skips it
    dir: ${paths.output_root}/${name}/runs/${method.name}/seed_${seed}
  sweep:
    dir: ${paths.output_root}/${name}/multirun
    # one directory per (method, seed): a rerun of the sweep finds its finished jobs there and
    # skips them. Sweeping other keys too? Put them into the subdir (or the name), e.g.
    # hydra.sweep.subdir='${method.name}/seed_${seed}/clearance_${env.task_kwargs.clearance}'
    subdir: ${method.name}/seed_${seed}
  job:
    chdir: false
  callbacks:
    compare:
      _target_: lfd_torch.eval.callbacks.CompareOnMultirunEnd
