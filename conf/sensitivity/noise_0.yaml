# @package _global_
# An operator without noise (position, yaw and joint noise 0; bias and error rate at their defaults).
method:
  name: corrections_std.noise_0
  params:
    name: corrections_std.noise_0
    operator:
      noise_position: 0.0
      noise_yaw_deg: 0.0
      noise_joint: 0.0
