# Baseline of the corrections experiment: at an unexpected collision the teacher records one more
# whole demonstration and the GMM is refitted (K by BIC), up to max_corrections re-demonstrations.
name: redemonstration
target: lfd_torch.policies.corrections:CorrectionGMMPolicy
params:
  name: redemonstration
  strategy: redemonstration
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  max_corrections: 8
