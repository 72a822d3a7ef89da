# Model-accelerated SAC (seed 003 sec. 4, Algorithm 1) on the peg-in-hole:
# lfd_torch.rl.model_accelerated.SACGPAgent(config=params.config, acceleration=params.acceleration, seed=params.seed).
# `config` is lfd_torch.rl.sac.SACConfig with the same values as method=sac (plain SAC: seed 003 Table 1);
# `acceleration` is lfd_torch.rl.model_accelerated.ModelAccelerationConfig: Table 1's n = 4 expansion
# steps, lambda = 0.8, N = 3 imagined updates per real update; the GP is refitted after every episode
# on the latest 400 real transitions (sec. 5.1), L-BFGS, 50 iterations the first time, 10 warm-started
# iterations afterwards, float64. Unknown keys are rejected, partial overrides keep the defaults, e.g.
# method.params.acceleration.imagination=0 (lambda-return only) or method.params.acceleration.horizon=0
# (imagination only).
name: sac_gp
target: lfd_torch.rl.model_accelerated:SACGPAgent
params:
  seed: ${seed}
  config:
    batch_size: 64
    learning_rate: 0.0003
    tau: 0.005
    buffer_size: 3000
    hidden_sizes: [32, 32]
    gamma: 0.99
    target_entropy: -7.0
    gradient_steps: 50
    train_freq_episodes: 1
    learning_starts: 64
    ent_coef_init: 1.0
    device: cpu
    torch_threads: 1
    progress: true
    checkpoint_every: 1
    resume: true
    eval_every: 0
  acceleration:
    horizon: 4
    lam: 0.8
    imagination: 3
    gp_window: 400
    gp_iterations: 50
    gp_warm_iterations: 10
    gp_dtype: float64
    imagined_update: full
