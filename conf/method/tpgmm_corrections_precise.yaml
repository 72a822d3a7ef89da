# tpgmm_corrections with a precise operator: one who moves the part all the way to the right pose
# (no bias) with 0.1 mm per axis, 0.1 deg of yaw and 0.1 mrad per joint (~0.06 mm at the tip) of
# scatter -- e.g. a setter guiding the part with a pin gauge in the bore rather than by eye. The
# chance of a wrong correction is the default operator's (10 % per episode, 5 mm off). Everything
# else is tpgmm_corrections.
name: tpgmm_corrections_precise
target: lfd_torch.policies.corrections_tp:CorrectionTPGMMPolicy
params:
  name: tpgmm_corrections_precise
  strategy: correction
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  k: null
  alpha: 1.0
  sigma_x_form: std
  sigma_y: null
  max_corrections: 8
  correct_not_seated: true
  impedance_phase: 0.0
  operator:
    bias: 0.0                # reaches the ideal pose (the default operator stops 25 % short)
    noise_position: 0.0001   # [m] per axis (default 0.5 mm)
    noise_yaw_deg: 0.1       # (default 0.5 deg)
    noise_joint: 0.0001      # [rad] per moving joint (default 0.5 mrad)
    error_rate: 0.1          # as the default operator
    wrong_offset: 0.005
    tie: 0.001
