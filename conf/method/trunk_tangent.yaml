# Seed 004 on the trunk: attractor encoding (eq. 1-2, gains 500 / 50 / 250 / 25), full-pose TP-GMM
# (K = 3) with the frame-relative tangent-space orientation (log map), beyond the paper,
# GMR, eq. 1-2 integrated into the reference of the trunk's task-space controller.
# lfd_torch.policies.attractor.TrunkAttractorPolicy; params: TrunkAttractorConfig.
name: trunk_tangent
target: lfd_torch.policies.attractor:TrunkAttractorPolicy
params:
  name: trunk_tangent
  task: reach
  orientation: tangent
  n_components: 3
  gains: paper
  n_points: 100
  reg_covar: 0.0001
  hold_time: 1.5
  input_frame: world
  seed: ${seed}
