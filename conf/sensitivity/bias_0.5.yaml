# @package _global_
# An operator who stops half way (bias 0.5 instead of 0.25).
method:
  name: corrections_std.bias_0.5
  params:
    name: corrections_std.bias_0.5
    operator:
      bias: 0.5
