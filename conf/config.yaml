# Root config of experiments/run.py. Every key below `hydra` is checked against the structured
# schema lfd_torch.eval.config.ExperimentConfig (stored as `experiment_schema`): unknown keys and
# wrong types fail at composition, before anything runs.
defaults:
  - experiment_schema
  - _self_
  - env: pcb_insertion_v1   # PCB task v1 (frozen); env=pcb_insertion is v0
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
    # one directory per job: <method>/seed_<s>/<other swept or overridden keys> (empty for the
    # experiments' own sweeps), so rerunning the same command finds the finished jobs and skips them,
    # e.g. -m 'eval.conditions=[retrieval],[novel_initial],[novel_goal]' gives one job per condition
    subdir: ${method.name}/seed_${seed}/${hydra:job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys:
          - method
          - seed
          - experiment
          - launcher
          - runtime.resume
          - runtime.torch_threads
          - eval.progress
          - paths.output_root
  callbacks:
    compare:
      _target_: lfd_torch.eval.callbacks.CompareOnMultirunEnd
