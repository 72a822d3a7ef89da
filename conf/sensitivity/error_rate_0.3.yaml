# @package _global_
# Wrong corrections with per-episode chance 0.3 instead of 0.1.
method:
  name: corrections_std.error_rate_0.3
  params:
    name: corrections_std.error_rate_0.3
    operator:
      error_rate: 0.3
