# Single alpha-TP-GMR over the whole task, K = 8 (seed 000 baseline).
# `params` is the policy's config dataclass (lfd_torch.policies.POLICY_CONFIGS["tpgmm_k8"], stored as
# method/params/tpgmm_k8): every option with its default, type-checked; override e.g.
#   method.params.tracking.threshold=0.0003
# The job calls lfd_torch.policies.make_policy("tpgmm_k8", **params).
defaults:
  - params: tpgmm_k8
  - _self_

name: tpgmm_k8
target: null
