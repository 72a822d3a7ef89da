# SAC on the peg-in-hole with two documented method changes against conf/method/sac.yaml (the measured
# reasons are in the README's RL section, "Why SAC does not converge"; everything else is seed 003
# Table 1 as in sac.yaml):
# * ent_coef_init 0.005 (sac.yaml: 1.0, SB3's default; seed 003 gives no initial value): the initial
#   policy's entropy is 3.0-3.3 nats (measured at the first updates, 5 seeds), so the soft bonus
#   alpha * H per step starts at 0.005 * 3.3 = 0.017 = 1/N_max, the size of the per-step reward, instead
#   of 3.1 (190 x the per-step reward); alpha stays learned towards the target entropy -7.
# * observation_scale: each component of the eq. 6 state divided by its bound in seed 003's MDP (force
#   limit 70 N, moment limit 4 Nm, goal depth H = 0.03 m for p_z and delta p_z, |delta p_z| / H <= 1),
#   so every input lies in [-1, 1] (raw: forces up to 70 N beside p_z <= 0.03 m and delta p_z ~ 1e-4 m,
#   which the critic measurably ignores).
name: sac_scaled
target: lfd_torch.rl.sac:SACAgent
params:
  seed: ${seed}
  name: sac_scaled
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
