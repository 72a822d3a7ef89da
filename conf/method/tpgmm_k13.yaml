# Single alpha-TP-GMR over the whole task, K = 13 (seed 000 baseline).
# `params` is the policy's config dataclass (lfd_torch.policies.POLICY_CONFIGS["tpgmm_k13"], stored as
# method/params/tpgmm_k13): every option with its default, type-checked; override e.g.
#   method.params.tracking.threshold=0.0003
# The job calls lfd_torch.policies.make_policy("tpgmm_k13", **params).
defaults:
  - params: tpgmm_k13
  - _self_

name: tpgmm_k13
target: null
