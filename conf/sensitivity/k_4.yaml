# @package _global_
# K fixed at 4 instead of chosen by BIC from 1..12.
method:
  name: corrections_std.k_4
  params:
    name: corrections_std.k_4
    k: 4
