# @package _global_
# An operator who never gives a wrong correction (error rate 0 instead of 0.1).
method:
  name: corrections_std.error_rate_0
  params:
    name: corrections_std.error_rate_0
    operator:
      error_rate: 0.0
