# @package _global_
# The quick experiment (conf/experiment/sac_gp_peg_quick.yaml: 2 seeds, 12 training episodes, 0 / 3 / 6
# deg x 2 episodes, periodic 2 starts every 6 episodes) for the variants with the bonus and the state
# scaled to the MDP: model-accelerated SAC (method=sac_gp_scaled) and plain SAC (method=sac_scaled).
# The impedance baseline, sac and sac_gp are those of sac_gp_peg_quick (same env, starts and seeds).
defaults:
  - sac_gp_peg_quick
  - _self_

name: sac_gp_peg_quick_scaled

hydra:
  sweeper:
    params:
      method: sac_gp_scaled,sac_scaled
      seed: 0,1
