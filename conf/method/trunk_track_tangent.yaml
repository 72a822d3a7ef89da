# Seed 004 experiment 2 (time-invariant tracking): TP-GMM over [o_cup (3), attractor pose] (D = 10
# -> 9 in the tangent form), frames cup + base; the input rows are A_in = I, b_in = 0 in
# both frames (input_frame: world) so that the cup's position is informative in the cup frame too.
name: trunk_track_tangent
target: lfd_torch.policies.attractor:TrunkAttractorPolicy
params:
  name: trunk_track_tangent
  task: track
  orientation: tangent
  n_components: 5
  gains: paper
  n_points: 100
  reg_covar: 0.0001
  hold_time: 0.0
  input_frame: world
  seed: ${seed}
