# @package _global_
# K fixed at 8 instead of chosen by BIC from 1..12.
method:
  name: corrections_std.k_8
  params:
    name: corrections_std.k_8
    k: 8
