# Soft actor-critic on the peg-in-hole (seed 003 sec. 3.2) on stable-baselines3 2.9.2:
# lfd_torch.rl.sac.SACAgent(config=params.config, seed=params.seed). `config` is lfd_torch.rl.sac.SACConfig:
# seed 003 Table 1 (batch 64, lr 3e-4, tau 0.005, replay 3000, hidden 32 x 2 layers, gamma 0.99,
# target entropy -7, 50 gradient steps after each episode); unknown keys are rejected, partial overrides
# keep the defaults, e.g. method.params.config.gradient_steps=20.
# Why two hidden layers and learning_starts 64: see the lfd_torch.rl.sac module docstring.
name: sac
target: lfd_torch.rl.sac:SACAgent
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
    observation_scale: null   # the raw eq. 6 state (conf/method/sac_scaled.yaml scales it)
    device: cpu
    torch_threads: 1
    progress: true
    checkpoint_every: 1
    resume: true
    eval_every: 0
