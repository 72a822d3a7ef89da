# Baseline of the TP-GMM corrections experiment: the target-frame TP-GMM as fitted (one training roll-out).
name: tpgmm_no_correction
target: lfd_torch.policies.corrections_tp:CorrectionTPGMMPolicy
params:
  name: tpgmm_no_correction
  strategy: none
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  impedance_phase: 0.0
