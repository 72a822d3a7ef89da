# @package _global_
# Sigma_y (eq. 8) fixed at 1e-2 rad^2 per joint (0.1 rad std) instead of the responsible component's variances.
method:
  name: corrections_std.sigma_y_1e-2
  params:
    name: corrections_std.sigma_y_1e-2
    sigma_y: 1.0e-2
