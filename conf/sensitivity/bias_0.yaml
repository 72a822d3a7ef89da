# @package _global_
# An operator who reaches the ideal pose (bias 0 instead of 0.25).
method:
  name: corrections_std.bias_0
  params:
    name: corrections_std.bias_0
    operator:
      bias: 0.0
