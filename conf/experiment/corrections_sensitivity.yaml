# @package _global_
# Seed 001's sensitivity study (issue 13): the joint-space method with eq. 8's sigma_x read as a standard
# deviation (method=corrections_std, the reading that reached success on every set; the other reading
# is compared in corrections_insert_rotate), one parameter at a time around its defaults. Each variant
# is a named override set conf/sensitivity/<variant>.yaml applied on top of method=corrections_std
# (variant `default` overrides nothing); one job per (variant, seed), results in
# <output_root>/corrections_sensitivity/multirun/<variant>/seed_<s>/results.json, resumable (rerun the
# same command). At the end, corrections_report.md (one row per variant) and sensitivity_report.md /
# .json / sensitivity.png (lfd_torch.policies.corrections_report.sensitivity_report: each parameter's
# variants against `default` over the sets they share; also experiments/corrections_report.py
# --sensitivity DIR).
#
# Demonstration sets: alpha, Sigma_y and the operator act only where the uncorrected GMR collides; of
# sets 0-14 those are 0, 3, 4, 8, 12, 14 (episode 0 of corrections_std in results/corrections_insert_rotate,
# re-derived from its rerun at the run-seed fix, 1745cce / 35cd96a: the same six sets as before it;
# of 0-19 also 15 and 18). K changes the uncorrected GMR
# itself, so its variants also need the other nine sets:
#   python experiments/run.py experiment=corrections_sensitivity \
#     sensitivity=default,k_4,k_8 seed=1,2,5,6,7,9,10,11,13
# Every variant uses the same draws for a given set (lfd_torch.policies.corrections.RunSeeds: the
# training starts and the operator from method.params.train_seed and the run seed, so they differ
# between sets); train_seed_310000 / _320000 are no parameter of the method but other draws, the
# spread the other variants' differences compare with.
defaults:
  - /sensitivity: default   # the variant; a sweep key below
  - override /env: insert_rotate
  - override /dataset: insert_rotate_teacher
  - override /method: corrections_std
  - override /launcher: joblib

name: corrections_sensitivity

eval:
  conditions: [insert_rotate_start]
  plots: false              # the per-run Fig. 4 / 6 / 8 plots are not needed here (and cost ~20 % of a job)
  progress: false
  condition_params:
    insert_rotate_start:
      n_episodes: 10

hydra:
  mode: MULTIRUN
  sweep:
    subdir: ${hydra:runtime.choices.sensitivity}/seed_${seed}
  sweeper:
    params:
      seed: 0,3,4,8,12,14   # seed-major: an interrupted sweep has whole demonstration sets
      method: corrections_std   # the one method; each variant below applies on top of it
      sensitivity: default,alpha_0.25,alpha_0.5,sigma_y_1e-6,sigma_y_1e-2,noise_0,noise_3x,bias_0,bias_0.5,error_rate_0,error_rate_0.3,k_4,k_8,train_seed_310000,train_seed_320000
  callbacks:
    corrections_report:
      _target_: lfd_torch.policies.corrections_report.CorrectionsReportOnMultirunEnd
    sensitivity_report:
      _target_: lfd_torch.policies.corrections_report.SensitivityReportOnMultirunEnd
      reference: corrections_std
