# The two-phase framework with the paper's own K (seed 000 sec. 3.3: K = 8 approaching, K = 5 assembling)
# instead of the BIC choice; every other option at the two_phase defaults (lfd_torch.policies.make_policy).
# Reported beside two_phase under its own name (results, directories, tables).
name: two_phase_k8_5
target: lfd_torch.policies.registry:make_policy
params:
  name: two_phase
  approach:
    k: 8
  assembly:
    k: 5
