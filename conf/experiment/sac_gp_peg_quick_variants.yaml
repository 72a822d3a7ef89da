# @package _global_
# The quick experiment (conf/experiment/sac_gp_peg_quick.yaml: 2 seeds, 12 training episodes, 0 / 3 / 6
# deg x 2 episodes, periodic 2 starts every 6 episodes) for the documented variants of the README's GP
# section ("Why sac_gp leaves the envelope"): model-accelerated SAC whose imagined updates step only
# the critics (method=sac_gp_critic), model-accelerated SAC with the bonus and the state scaled to the
# MDP (method=sac_gp_scaled) and plain SAC with the same scaling (method=sac_scaled). The impedance
# baseline, sac and sac_gp are those of sac_gp_peg_quick (same env, starts and seeds).
defaults:
  - sac_gp_peg_quick
  - _self_

name: sac_gp_peg_quick_variants

hydra:
  sweeper:
    params:
      method: sac_gp_critic,sac_gp_scaled,sac_scaled
      seed: 0,1
