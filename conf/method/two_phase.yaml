# Two-phase framework (seed 000 sec. 2): approaching alpha-TP-GMR + assembling TP-GMR, switch strategy, orientation / wrench GMR, phase impedance.
# `params` is the policy's config dataclass (lfd_torch.policies.POLICY_CONFIGS["two_phase"], stored as
# method/params/two_phase): every option with its default, type-checked; override e.g.
#   method.params.tracking.threshold=0.0003
#   method.params.approach.criterion=heldout method.params.assembly.criterion=heldout  (K selection:
#   bic (default, the paper's) | aic | heldout; also orientation.criterion, wrench.criterion)
# The job calls lfd_torch.policies.make_policy("two_phase", **params).
defaults:
  - params: two_phase
  - _self_

name: two_phase
target: null
