# DDPG from demonstrations (Vecerik et al. 2017 / Nair et al. 2018) on the snap-fit: a documented
# variant of seed 002's DDPG, reported beside the paper's settings (issue 16; README, "DDPG from
# demonstrations"). lfd_torch.rl.ddpg_demo.DDPGDemoAgent: every setting of conf/method/ddpg.yaml (the
# paper's) plus: before training, demo_episodes episodes of the scripted resolved-rate teacher (reads
# the true base pose: a privileged demonstrator) from the env's own contact-switch starts, stored as
# ordinary transitions (same state, reward, done rule) in a separate demonstration buffer that is
# never overwritten; each mini-batch of 64 draws demo_batch_fraction of its rows from it (16) and the
# rest from the paper's 20 000-transition FIFO; a behaviour-cloning term with Nair et al.'s Q-filter
# on the demo rows, weight bc_weight. The measured reason: no exploration policy ever reaches a
# success with the paper's settings (README, "Why the paper's DDPG does not learn here").
name: ddpg_demo
target: lfd_torch.rl.ddpg_demo:DDPGDemoAgent
params:
  seed: ${seed}
  name: ddpg_demo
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
    demo_episodes: 100
    demo_down: 0.002
    demo_batch_fraction: 0.25
    bc_weight: 1.0
    q_filter: true
    demo_pretrain_steps: 0
    device: cpu
    torch_threads: 1
    progress: true
    checkpoint_every: 1
    resume: true
    eval_every: 0
