# Baseline of the corrections experiment: the GMM / GMR policy as fitted (one training roll-out).
name: no_correction
target: lfd_torch.policies.corrections:CorrectionGMMPolicy
params:
  name: no_correction
  strategy: none
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
