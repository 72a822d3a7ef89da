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
    # one directory per swept value combination, e.g. `method=two_phase,seed=3`: a rerun of the
    # sweep finds its finished jobs there and skips them
    subdir: ${hydra:job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys:
          - experiment
          - launcher
          - runtime.resume
          - runtime.torch_threads
          - eval.progress
          - paths.output_root
  callbacks:
    compare:
      _target_: lfd_torch.eval.callbacks.CompareOnMultirunEnd
