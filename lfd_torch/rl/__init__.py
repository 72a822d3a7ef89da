"""Reinforcement learning agents on the assembly envs (one module per agent, built on stable-baselines3).

* :mod:`lfd_torch.rl.agent` -- what the SB3 agents share: :class:`~lfd_torch.rl.agent.AgentConfig`
  (run settings, the shared checks, ``from_mapping``), :class:`~lfd_torch.rl.agent.SB3Agent` (the
  experiment method's life cycle: build, SB3's loop with one record per episode, progress, logs,
  evaluation hook, checkpoints, resume) and the stop at an episode boundary;
* :mod:`lfd_torch.rl.sac` -- SAC (seed 003 sec. 3.2) on SB3 2.9.2: :class:`SAC` (SB3's SAC with its
  update split into hooks for the model-accelerated variant), :class:`SACConfig` (seed 003 Table 1),
  :class:`SACAgent` (the experiment method);
* :mod:`lfd_torch.rl.model_accelerated` -- model-accelerated SAC (seed 003 sec. 4, Algorithm 1):
  :class:`~lfd_torch.rl.model_accelerated.ModelAcceleratedSAC` (GP lambda-return targets and imagined
  updates through :class:`SAC`'s hooks), :class:`~lfd_torch.rl.model_accelerated.SACGPAgent` (the
  experiment method); import it from there (it loads gpytorch);
* :mod:`lfd_torch.rl.ddpg` -- DDPG with adaptive parameter-space noise (seed 002 sec. III-B):
  :class:`~lfd_torch.rl.ddpg.DDPGAgent`;
* :mod:`lfd_torch.rl.ddpg_demo` -- DDPG from demonstrations (Vecerik et al. 2017 / Nair et al. 2018),
  a documented variant for the snap-fit: the scripted teacher's episodes in a separate buffer sampled
  in a fixed ratio, a Q-filtered BC term: :class:`~lfd_torch.rl.ddpg_demo.DDPGDemoAgent`;
* :mod:`lfd_torch.rl.impedance` -- seed 003's "pure impedance control" baseline (fixed desired force);
* :mod:`lfd_torch.rl.checkpoint` -- tensor-only checkpoints of SB3 off-policy agents (weights-only load);
* :mod:`lfd_torch.rl.episodes` -- seeded training resets, per-episode summaries and traces, the one
  builder of training records (:func:`~lfd_torch.rl.episodes.training_record`);
* :mod:`lfd_torch.rl.plots` -- seed 003 Fig. 6 (reward / success vs episodes over seeds), Fig. 7
  (critic losses), Fig. 10 (one episode's force / moment / depth traces).

The agents are :class:`lfd_torch.eval.method.Method` s: the experiment runner
(:func:`lfd_torch.eval.pipeline.run_experiment`) trains and evaluates them like every other method.
"""

from lfd_torch.rl.impedance import ImpedanceBaseline, ImpedanceConfig
from lfd_torch.rl.sac import SAC, SACAgent, SACConfig

__all__ = ["SAC", "SACAgent", "SACConfig", "ImpedanceBaseline", "ImpedanceConfig"]
