# @package _global_
# The sac_peg study (seed 003 in simulation, lfd_torch/PegInHole-v0 unchanged) with the SAC method
# variant of conf/method/sac_scaled.yaml (initial entropy coefficient and state scaled to the MDP's
# reward and bounds; the measured reasons are in the README's RL section). 5 seeds x 135 training
# episodes, evaluated at 0-6 deg x 20 episodes, periodic evaluation every 10 episodes on 5 starts: the
# same conditions as sac_peg, so its impedance results (results/sac_peg/impedance, same env version)
# are the baseline. One seed per job: `python experiments/run.py experiment=sac_peg_scaled
# 'hydra.sweeper.params.seed=0'`; each job resumes from its last checkpoint when run again.
defaults:
  - sac_peg
  - _self_

name: sac_peg_scaled

hydra:
  sweeper:
    params:
      method: sac_scaled
      seed: range(5)
