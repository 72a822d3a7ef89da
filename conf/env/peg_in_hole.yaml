# Seed 003's peg-in-hole (lfd_torch/PegInHole-v0): 15 mm steel peg, 35 mm bore, 0.1 mm diametral
# clearance (the paper's parts: 0.02 mm, see the README's RL section), admittance control (seed 003
# eq. 1-3, 125 Hz) over the 1 kHz Cartesian impedance, policy at 2 Hz, N_max = 60 steps (30 s),
# 70 N / 4 Nm limits, start within +-0.1 mm and +-4 deg, success at 30 mm depth inside the bore.
task: peg_in_hole
env_id: lfd_torch/PegInHole-v0
robot: panda
policy_rate: 2.0
max_episode_time: 30.0
force_limit: 70.0
abort_on_collision: false
settle_time: 0.0
task_kwargs:
  peg: steel15
  clearance: 0.0001
  goal_depth: 0.030
  lateral_error: 0.0001
  angular_error_deg: 4.0
  # safety envelope on the commanded pose (lfd_torch.sim.tasks.peg_in_hole.PegWorkspace)
  workspace:
    lateral: 0.005
    tilt_deg: 10.0
    height: 0.015
    below_floor: 0.010
