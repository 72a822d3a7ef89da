# Seed 004 on the trunk: attractor encoding (eq. 1-2, gains 500 / 50 / 250 / 25), full-pose TP-GMM
# (K = 3) with the frame-relative tangent-space orientation (log map), beyond the paper, GMR per frame
# then the product (fusion: outputs; eq. 3's product-then-GMR moved the end component's time mean and
# ended 0.31 m off a novel goal, lfd_torch.policies.attractor "Fusion order"), eq. 1-2 integrated into the reference of the trunk's task-space controller.
# lfd_torch.policies.attractor.TrunkAttractorPolicy; params: TrunkAttractorConfig.
name: trunk_tangent
target: lfd_torch.policies.attractor:TrunkAttractorPolicy
params:
  name: trunk_tangent
  task: reach
  orientation: tangent
  fusion: outputs
  n_components: 3
  gains: paper
  n_points: 100
  reg_covar: 0.0001
  hold_time: 1.5
  input_frame: world
  seed: ${seed}
