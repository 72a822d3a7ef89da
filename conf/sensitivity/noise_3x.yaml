# @package _global_
# Operator noise 3x the default: 1.5 mm per axis, 1.5 deg yaw, 1.5 mrad per moving joint.
method:
  name: corrections_std.noise_3x
  params:
    name: corrections_std.noise_3x
    operator:
      noise_position: 0.0015
      noise_yaw_deg: 1.5
      noise_joint: 0.0015
