# Seed 002's snap-fit (lfd_torch/SnapFit-v0): cover pressed onto a base with two spring-loaded latches,
# joint-offset actions (eq. 2) on a joint impedance, the 26-d state (eq. 1), rewards eq. 4-6, step_max
# 20 at 2 Hz (10 s), excessive force 40 N, the safety limits of sec. III-C (joint-torque ranges,
# cover workspace) and the contact start (descent until |F_z| > F_th and |p_z| < p_th). See
# lfd_torch/sim/tasks/snap_fit.py and the README's seed 002 section.
task: snap_fit
env_id: lfd_torch/SnapFit-v0
robot: panda
policy_rate: 2.0
max_episode_time: 10.0
force_limit: 40.0
abort_on_collision: false
settle_time: 0.0
task_kwargs: {}
