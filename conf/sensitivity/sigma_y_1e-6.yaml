# @package _global_
# Sigma_y (eq. 8) fixed at 1e-6 rad^2 per joint (1 mrad std) instead of the responsible component's variances.
method:
  name: corrections_std.sigma_y_1e-6
  params:
    name: corrections_std.sigma_y_1e-6
    sigma_y: 1.0e-6
