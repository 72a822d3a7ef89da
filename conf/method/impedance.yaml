# Seed 003's "pure impedance control" baseline: a constant desired wrench [fx, fy, fz, mx, my] (N, Nm,
# hole frame, pressing into the hole is fz > 0) through the admittance controller; nothing to learn.
# lfd_torch.rl.impedance.ImpedanceBaseline(config=params.config).
name: impedance
target: lfd_torch.rl.impedance:ImpedanceBaseline
params:
  config:
    desired_wrench: [0.0, 0.0, 25.0, 0.0, 0.0]
