# Model-accelerated SAC (method=sac_gp) with the two documented changes of method=sac_scaled (see
# conf/method/sac_scaled.yaml and the README's RL section, "Why SAC does not converge"):
# ent_coef_init 0.005 and the eq. 6 state divided by its MDP bounds (70 N, 4 Nm, H = 0.03 m) before the
# actor, the critics and the replay buffer see it; the GP and the reward on predicted states still work
# in the env's units (ModelAcceleratedSAC divides the scale out). Everything else as sac_gp.yaml.
# Measured (README GP section, "Why sac_gp leaves the envelope", experiments/sac_gp_diagnose.py): with
# alpha_0 = 0.005 the entropy term no longer holds the actor at the 25 N press, and the start action
# wanders from the first update round on (lateral force 3.4-4.0 N after 200 updates), so this variant
# does not stop the drift in the instrumented 12-episode runs (seeds 0, 1); it is the sac_scaled
# counterpart for the full study.
name: sac_gp_scaled
target: lfd_torch.rl.model_accelerated:SACGPAgent
params:
  seed: ${seed}
  name: sac_gp_scaled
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
    ent_coef_init: 0.005
    observation_scale: [0.014285714285714285, 0.014285714285714285, 0.014285714285714285, 0.25, 0.25,
                        33.333333333333336, 33.333333333333336]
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
