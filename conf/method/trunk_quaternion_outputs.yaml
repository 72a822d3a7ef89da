# Seed 004 on the trunk: attractor encoding (eq. 1-2, gains 500 / 50 / 250 / 25), full-pose TP-GMM
# (K = 3) with quaternion-matrix task parameters A = blockdiag(1, R, Q), b = [0, o, 0] (eq. 3-4),
# GMR per frame then the product (fusion: outputs, as trunk_tangent; the paper's eq. 3 is
# trunk_quaternion), eq. 1-2 integrated into the reference of the trunk's task-space controller.
# lfd_torch.policies.attractor.TrunkAttractorPolicy; params: TrunkAttractorConfig.
name: trunk_quaternion_outputs
target: lfd_torch.policies.attractor:TrunkAttractorPolicy
params:
  name: trunk_quaternion_outputs
  task: reach
  orientation: quaternion
  fusion: outputs
  n_components: 3
  gains: paper
  n_points: 100
  reg_covar: 0.0001
  hold_time: 1.5
  input_frame: world
  seed: ${seed}
