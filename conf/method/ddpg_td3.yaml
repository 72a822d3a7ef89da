# Seed 002's DDPG (conf/method/ddpg.yaml: every setting of the paper as there) with TD3's three
# corrections (Fujimoto et al. 2018) -- a documented variant, not the paper's method. The measured
# reason (README, "DDPG with a multi-modal state", "Why the paper's DDPG does not learn here"): on its
# own replay buffer the paper-settings critic (cbbb521, 1200 episodes) values the actor's actions
# above zero (Q(s, mu(s)) +0.08 on states 8+ steps before the end, realised return -0.26) although no
# reward in the buffer is positive (1154 episode ends, all failed, mean -0.96): the actor climbs the
# critic's over-estimate. Built and tested, not run yet. Changes: two critics
# and the minimum of their targets, the actor and the targets updated every second critic update,
# clipped Gaussian noise (0.2, clip 0.5, SB3's [-1, 1] scale; TD3's values) on the target action.
name: ddpg_td3
target: lfd_torch.rl.ddpg:DDPGAgent
params:
  seed: ${seed}
  name: ddpg_td3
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
    n_critics: 2
    policy_delay: 2
    target_policy_noise: 0.2
    target_noise_clip: 0.5
    device: cpu
    torch_threads: 1
    progress: true
    checkpoint_every: 1
    resume: true
    eval_every: 0
