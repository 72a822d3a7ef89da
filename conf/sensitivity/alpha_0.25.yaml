# @package _global_
# alpha (eq. 6's prior factor) 0.25 instead of 1.
method:
  name: corrections_std.alpha_0.25
  params:
    name: corrections_std.alpha_0.25
    alpha: 0.25
