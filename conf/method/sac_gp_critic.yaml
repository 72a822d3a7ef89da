# Model-accelerated SAC (method=sac_gp) whose imagined updates step only the critics and their targets
# (acceleration.imagined_update: critic); the actor and the entropy coefficient get one update per real
# update, 50 per episode as in plain SAC, instead of Algorithm 1's 200 (50 real + 150 imagined). A
# documented variant, not the paper's algorithm; everything else as sac_gp.yaml.
# Why (README GP section, "Why sac_gp leaves the envelope", measured with experiments/sac_gp_diagnose.py):
# with Table 1's settings the entropy term holds the deterministic actor at the centre of the action box
# (the 25 N press) until the critic's gradient outgrows it; 4x the actor / alpha updates per episode
# decay alpha and grow Q 4x sooner in episodes, so sac_gp's start action drifts to lateral forces of
# 2.7-5.2 N within 5 rounds (plain SAC's update count: 0.6 N) and the peg leaves the envelope.
name: sac_gp_critic
target: lfd_torch.rl.model_accelerated:SACGPAgent
params:
  seed: ${seed}
  name: sac_gp_critic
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
    imagined_update: critic
