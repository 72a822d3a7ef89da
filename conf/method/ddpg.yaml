# Seed 002's DDPG pose adjustment (sec. III-B, Algorithm 1) on stable-baselines3 2.9.2:
# lfd_torch.rl.ddpg.DDPGAgent(config=params.config, seed=params.seed). `config` is
# lfd_torch.rl.ddpg.DDPGConfig: actor / critic (300, 200) ReLU, Adam, critic lr 1e-4, actor lr 1e-5,
# gamma 0.9, tau 0.001, replay 20000, one mini-batch size (64) for both networks, one update per env
# step; OU action noise early, then adaptive parameter-space noise (Plappert et al. 2018) once the
# success rate over the last 10 training episodes is >= 0.5 or after switch_max_episodes episodes.
# Unknown keys are rejected, partial overrides keep the defaults (method.params.config.gamma=0.7).
name: ddpg
target: lfd_torch.rl.ddpg:DDPGAgent
params:
  seed: ${seed}
  config:
    critic_learning_rate: 0.0001
    actor_learning_rate: 0.00001
    gamma: 0.9
    tau: 0.001
    buffer_size: 20000
    batch_size: 64
    hidden_sizes: [300, 200]
    optimizer: adam
    learning_starts: 64
    train_freq_steps: 1
    gradient_steps: 1
    ou_sigma: 0.3
    ou_theta: 0.15
    ou_dt: 0.05
    parameter_noise: true
    param_sigma: 0.01
    param_target_distance: 0.1
    param_factor: 1.01
    switch_window: 10
    switch_success_rate: 0.5
    switch_max_episodes: 300
    state_features: all
    grid: 0.001
    device: cpu
    torch_threads: 1
    progress: true
    checkpoint_every: 1
    resume: true
    eval_every: 0
