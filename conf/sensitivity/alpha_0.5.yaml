# @package _global_
# alpha (eq. 6's prior factor) 0.5 instead of 1.
method:
  name: corrections_std.alpha_0.5
  params:
    name: corrections_std.alpha_0.5
    alpha: 0.5
