# Single alpha-TP-GMR over the whole task, K by BIC.
# `params` is the policy's config dataclass (lfd_torch.policies.POLICY_CONFIGS["tpgmm_bic"], stored as
# method/params/tpgmm_bic): every option with its default, type-checked; override e.g.
#   method.params.tracking.threshold=0.0003
#   method.params.criterion=heldout  (K selection: bic (default, the paper's) | aic | heldout)
# The job calls lfd_torch.policies.make_policy("tpgmm_bic", **params).
defaults:
  - params: tpgmm_bic
  - _self_

name: tpgmm_bic
target: null
