# Seed 001, Algorithm 1: joint-space GMM (K by BIC) / GMR on the decaying variable, one Gaussian per
# operator correction at an unexpected collision (eq. 6-8), until a collision-free episode or
# max_corrections. Options: lfd_torch.policies.corrections.CorrectionPolicyConfig / OperatorConfig.
name: corrections
target: lfd_torch.policies.corrections:CorrectionGMMPolicy
params:
  name: corrections
  strategy: correction
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  k: null
  alpha: 1.0
  sigma_x_form: variance    # eq. 8 read literally (d / 3 as a variance); "std": d / 3 as a std
  sigma_y: null             # null: the responsible component's output variances
  max_corrections: 8
  correct_not_seated: true
  operator:
    bias: 0.25              # stops 25 % short of the ideal pose
    noise_position: 0.0005  # [m] per axis
    noise_yaw_deg: 0.5
    noise_joint: 0.0005     # [rad] per moving joint
    error_rate: 0.1         # per-episode chance of a wrong correction
    wrong_offset: 0.005     # [m]
    tie: 0.001
