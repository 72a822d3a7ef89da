# Seed 001's correction loop on a target-frame TP-GMM of the EE pose (sec. III-B's last paragraph;
# lfd_torch.policies.corrections_tp): position and frame-relative log-map orientation relative to the
# receptacle's EE goal pose, GMR on the decaying variable, executed by the Cartesian impedance
# controller ("pose" actions); one Gaussian per operator correction (eq. 6-8), stored in the target
# frame. Options: lfd_torch.policies.corrections_tp.CorrectionTPPolicyConfig / OperatorConfig.
name: tpgmm_corrections
target: lfd_torch.policies.corrections_tp:CorrectionTPGMMPolicy
params:
  name: tpgmm_corrections
  strategy: correction
  n_points: 200
  ks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
  k: null
  alpha: 1.0
  sigma_x_form: std         # eq. 8's d / 3 as a std (the reading that worked in joint space); "variance": literal
  sigma_y: null             # null: the responsible component's output variances; or [m^2, rad^2]
  max_corrections: 8
  correct_not_seated: true
  impedance_phase: 0.0      # the approaching gains (6000 N/m)
  operator:
    bias: 0.25
    noise_position: 0.0005
    noise_yaw_deg: 0.5
    noise_joint: 0.0005
    error_rate: 0.1
    wrong_offset: 0.005
    tie: 0.001
