"""Soft actor-critic on the peg-in-hole (seed 003 sec. 3.2), built on stable-baselines3 2.9.2.

* :class:`SAC` subclasses ``stable_baselines3.SAC`` (not a fork). Its :meth:`SAC.train` is SB3's
  update loop split into hooks, op for op the same (a test checks that the subclass reproduces plain
  SB3 SAC weight for weight): :meth:`SAC.gradient_step` (one update of the entropy coefficient,
  critics, actor and target critics from a mini-batch), :meth:`SAC.critic_target_values` (the TD(0)
  soft target ``y = r + gamma (1 - d) (min_j Q'_j(s', a') - alpha log pi(a'|s'))``, eq. 15 / 28 with
  n = 0) and :meth:`SAC.after_gradient_step` (no-op). The model-accelerated variant (next issue)
  overrides ``critic_target_values`` with the lambda-return over GP roll-outs (eq. 28-29) and
  ``after_gradient_step`` with the imagined updates (Algorithm 1, lines 11-16), which can call
  ``gradient_step`` on a batch of virtual transitions. Each gradient step's Q1 / Q2 / actor /
  entropy losses go to :attr:`SAC.update_history` (seed 003 Fig. 7) and SB3's logger.
* :class:`SACConfig`: seed 003 Table 1 as the defaults (every SB3 setting that differs from SB3's
  defaults is set explicitly); the run settings and the shared checks are
  :class:`lfd_torch.rl.agent.AgentConfig`'s.
* :class:`SACAgent`: the experiment method, an :class:`lfd_torch.rl.agent.SB3Agent` (the life cycle
  every SB3 agent of the project shares): ``learn`` runs SB3's own loop (``collect_rollouts``, one
  episode, then ``gradient_steps`` updates) and turns each finished training episode into one
  :class:`~lfd_torch.eval.results.EpisodeRecord` (``stage="train"``,
  :func:`lfd_torch.rl.episodes.training_record`); ``act`` is the deterministic actor (the
  tanh-squashed mean). Progress bar over episodes, SB3 logger to CSV + TensorBoard, a periodic
  evaluation hook (the runner's ``evaluate``, through ``run_episode``), tensor-only checkpoints
  (:mod:`lfd_torch.rl.checkpoint`) and resume; in an experiment, logs and checkpoints go to the run
  directory (:meth:`~lfd_torch.rl.agent.SB3Agent.begin_run`). What this module adds: the model
  (:class:`SAC`, with :class:`ScaledObservation` when set), the scaled observation in ``act``, the
  losses per update round in ``results.json`` and every gradient step's losses in the checkpoint.

Why these settings (seed 003 Table 1 and sec. 5.1; SB3's default in brackets):

* ``batch_size`` 64 [256], ``learning_rate`` 3e-4 [same], ``tau`` 0.005 [same], ``gamma`` 0.99
  [same], ``buffer_size`` 3000 [1e6], ``target_entropy`` -7 [-dim(A) = -5: the paper's value],
  ``train_freq`` one episode and ``gradient_steps`` 50 [1 step, 1] (Algorithm 1: T = 50 updates after
  each assembly trial), the entropy coefficient learned from 1.0 [same].
* ``hidden_sizes`` (32, 32): Table 1 gives the hidden layer *size* (32) but not the number of layers;
  two is SAC's reference architecture (Haarnoja et al. 2018) and SB3's default ``net_arch``, and
  nothing in the paper says otherwise. Actor and both critics use it.
* ``learning_starts`` 64 [100]: the paper starts updating after the first trial; SB3 does not update
  before ``learning_starts`` env steps and draws those steps' actions uniformly from the action box.
  64 = one mini-batch: no update from a buffer holding fewer transitions than one batch (a 64-sample
  batch drawn with replacement from a handful of transitions fits the critic to one short episode).
  That is one to a few warm-up episodes (a successful insertion takes 3-20 steps, a failure up to
  N_max = 60), counted in the training budget like every other episode.
* The env (``lfd_torch/PegInHole-v0``, action mode ``"force"``) supplies the rest of sec. 5.1: action
  limits ``[-5, -5, 20, -0.5, -0.5]`` .. ``[5, 5, 30, 0.5, 0.5]`` (N, Nm), N_max = 60 steps at 2 Hz,
  70 N / 4 Nm, start within +-0.1 mm and +-4 deg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import SAC as _SB3SAC
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import polyak_update

from lfd_torch.eval.method import EnvRequirements
from lfd_torch.rl.agent import AgentConfig, SB3Agent, StopAtEpisodeBoundary

__all__ = ["SAC", "SACConfig", "SACAgent", "ScaledObservation", "UPDATE_KEYS"]

#: per-gradient-step quantities kept in :attr:`SAC.update_history`
UPDATE_KEYS = ("q1_loss", "q2_loss", "critic_loss", "actor_loss", "ent_coef", "ent_coef_loss")


class SAC(StopAtEpisodeBoundary, _SB3SAC):
    """SB3's SAC with its update split into hooks (see the module docstring); same constructor.

    Extra state: :attr:`update_history` (``{key: [value per gradient step]}`` for :data:`UPDATE_KEYS`)
    and :attr:`stop_requested` (:class:`lfd_torch.rl.agent.StopAtEpisodeBoundary`: set by a callback
    at the end of an episode, SB3 still runs that episode's updates, then the training loop ends at
    the episode boundary, which SB3's own ``on_step -> False`` cannot: it skips the last episode's
    updates).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.update_history: dict[str, list[float]] = {k: [] for k in UPDATE_KEYS}
        super().__init__(*args, **kwargs)

    # ------------------------------------------------------------------ the update, with hooks
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` updates from mini-batches of the replay buffer (SB3's ``SAC.train``)."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)
        stats: dict[str, list[float]] = {k: [] for k in UPDATE_KEYS}
        for step in range(gradient_steps):
            assert self.replay_buffer is not None
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            self.gradient_step(replay_data, step, stats)
            self.after_gradient_step(replay_data, step, stats)
        self._n_updates += gradient_steps
        for k in UPDATE_KEYS:
            self.update_history[k].extend(stats[k])
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(stats["ent_coef"]))
        self.logger.record("train/actor_loss", np.mean(stats["actor_loss"]))
        self.logger.record("train/critic_loss", np.mean(stats["critic_loss"]))
        self.logger.record("train/q1_loss", np.mean(stats["q1_loss"]))
        self.logger.record("train/q2_loss", np.mean(stats["q2_loss"]))
        if len(stats["ent_coef_loss"]) > 0:
            self.logger.record("train/ent_coef_loss", np.mean(stats["ent_coef_loss"]))

    def gradient_step(
        self, replay_data: ReplayBufferSamples, step: int, stats: dict[str, list[float]] | None = None
    ) -> None:
        """One SAC update from a batch (eq. 15, 20-22), in SB3's order: entropy coefficient, critics,
        actor, then the Polyak update of the target critics every ``target_update_interval`` steps.

        :param replay_data: a batch (observations (B, 7), actions (B, 5) scaled to [-1, 1], next
            observations, dones (B, 1), rewards (B, 1)); real or imagined transitions.
        :param step: index of this update within the current :meth:`train` call.
        :param stats: lists to append this step's losses to (keys :data:`UPDATE_KEYS`).
        """
        if self.use_sde:
            self.actor.reset_noise()
        actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
        log_prob = log_prob.reshape(-1, 1)
        ent_coef_loss = None
        if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
            ent_coef = torch.exp(self.log_ent_coef.detach())
            assert isinstance(self.target_entropy, float)
            ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
            if stats is not None:
                stats["ent_coef_loss"].append(ent_coef_loss.item())
        else:
            ent_coef = self.ent_coef_tensor
        if stats is not None:
            stats["ent_coef"].append(ent_coef.item())
        if ent_coef_loss is not None and self.ent_coef_optimizer is not None:
            self.ent_coef_optimizer.zero_grad()
            ent_coef_loss.backward()
            self.ent_coef_optimizer.step()

        with torch.no_grad():
            target_q_values = self.critic_target_values(replay_data, ent_coef)
        current_q_values = self.critic(replay_data.observations, replay_data.actions)
        q_losses = [F.mse_loss(current_q, target_q_values) for current_q in current_q_values]
        critic_loss = 0.5 * sum(q_losses)
        assert isinstance(critic_loss, torch.Tensor)
        if stats is not None:
            stats["critic_loss"].append(critic_loss.item())
            stats["q1_loss"].append(q_losses[0].item())
            stats["q2_loss"].append(q_losses[1].item() if len(q_losses) > 1 else float("nan"))
        self.critic.optimizer.zero_grad()
        critic_loss.backward()
        self.critic.optimizer.step()

        q_values_pi = torch.cat(self.critic(replay_data.observations, actions_pi), dim=1)
        min_qf_pi, _ = torch.min(q_values_pi, dim=1, keepdim=True)
        actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
        if stats is not None:
            stats["actor_loss"].append(actor_loss.item())
        self.actor.optimizer.zero_grad()
        actor_loss.backward()
        self.actor.optimizer.step()

        if step % self.target_update_interval == 0:
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

    def critic_target_values(self, replay_data: ReplayBufferSamples, ent_coef: torch.Tensor) -> torch.Tensor:
        """The critic target ``y`` (B, 1) for a batch (called under ``torch.no_grad``).

        Default: SB3's TD(0) soft target with the minimum of the target critics. The next issue's
        lambda-return (seed 003 eq. 28-29) overrides this.
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
        next_q_values = torch.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
        next_q_values, _ = torch.min(next_q_values, dim=1, keepdim=True)
        next_q_values = next_q_values - ent_coef * next_log_prob.reshape(-1, 1)
        return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

    def after_gradient_step(
        self, replay_data: ReplayBufferSamples, step: int, stats: dict[str, list[float]] | None
    ) -> None:
        """Hook after each real gradient step (default: nothing). The model-accelerated variant runs
        its imagined updates here (seed 003 Algorithm 1, lines 11-16)."""


class ScaledObservation(gym.ObservationWrapper):
    """The env's observation times fixed per-component factors (:attr:`SACConfig.observation_scale`).

    :param env: an env with a 1-d Box observation space of ``len(scale)`` components.
    :param scale: factors (D,), positive.
    """

    def __init__(self, env: gym.Env, scale: Sequence[float]) -> None:
        super().__init__(env)
        space = env.observation_space
        self.scale = np.asarray(scale, dtype=np.float64)
        if not isinstance(space, gym.spaces.Box) or space.shape != self.scale.shape:
            raise ValueError(
                f"observation_scale has {self.scale.size} factors but the observation space is {space}"
            )
        self.observation_space = gym.spaces.Box(
            space.low * self.scale, space.high * self.scale, dtype=space.dtype
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """``observation * scale`` (D,)."""
        return (np.asarray(observation) * self.scale).astype(self.observation_space.dtype)


@dataclass(frozen=True)
class SACConfig(AgentConfig):
    """SAC hyper-parameters (seed 003 Table 1 defaults, see the module docstring) and run settings.

    :param batch_size / learning_rate / tau / buffer_size / gamma / target_entropy: Table 1.
    :param hidden_sizes: hidden layers of the actor and of each critic.
    :param gradient_steps: updates after each training episode (Table 1's T).
    :param train_freq_episodes: episodes collected between update rounds.
    :param learning_starts: env steps before the first update (uniform random actions until then).
    :param ent_coef_init: initial entropy coefficient alpha (learned).
    :param observation_scale: per-component factors (one per state component) the agent multiplies
        the env's observation by before the networks see it (training, replay buffer and ``act``
        alike); None (default): the raw state. Seed 003's eq. 6 state mixes N, Nm and m
        (``[f_x, f_y, f_z, m_x, m_y, p_z, delta p_z]``: tens of N beside a depth of at most 0.03 m
        and a per-step change of ~1e-4 m); see the README's RL section for what that does to the critic.
    :param device / torch_threads / log_dir / log_formats / progress / checkpoint_dir /
        checkpoint_every / resume / eval_every: the run settings of :class:`lfd_torch.rl.agent.AgentConfig`.
    """

    AT_LEAST_ONE: ClassVar[tuple[str, ...]] = ("batch_size", "buffer_size", "train_freq_episodes")

    batch_size: int = 64
    learning_rate: float = 3e-4
    tau: float = 0.005
    buffer_size: int = 3000
    hidden_sizes: tuple[int, ...] = (32, 32)
    gamma: float = 0.99
    target_entropy: float = -7.0
    gradient_steps: int = 50
    train_freq_episodes: int = 1
    learning_starts: int = 64
    ent_coef_init: float = 1.0
    observation_scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.observation_scale is not None:
            scale = tuple(float(x) for x in self.observation_scale)
            if not scale or not all(math.isfinite(x) and x > 0 for x in scale):
                raise ValueError(
                    "SACConfig.observation_scale must be positive finite factors, "
                    f"got {self.observation_scale!r}"
                )
            object.__setattr__(self, "observation_scale", scale)
        if not (self.learning_rate > 0 and self.ent_coef_init > 0):
            raise ValueError("SACConfig.learning_rate and ent_coef_init must be > 0")
        if not math.isfinite(self.target_entropy):
            raise ValueError(f"SACConfig.target_entropy must be finite, got {self.target_entropy}")

    def sb3_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :class:`SAC` for these settings (every one set explicitly)."""
        return {
            "learning_rate": self.learning_rate,
            "buffer_size": self.buffer_size,
            "learning_starts": self.learning_starts,
            "batch_size": self.batch_size,
            "tau": self.tau,
            "gamma": self.gamma,
            "train_freq": (self.train_freq_episodes, "episode"),
            "gradient_steps": self.gradient_steps,
            "ent_coef": f"auto_{self.ent_coef_init}",
            "target_entropy": self.target_entropy,
            "target_update_interval": 1,
            "policy_kwargs": {"net_arch": list(self.hidden_sizes)},
            "device": self.device,
        }


class SACAgent(SB3Agent):
    """SAC as an experiment method (see the module docstring); the life cycle (``begin_run``,
    ``learn`` in SB3's loop, records, logs, evaluation hook, checkpoints, resume) is
    :class:`lfd_torch.rl.agent.SB3Agent`'s.

    :param config: :class:`SACConfig` or a mapping of its fields (partial overrides keep defaults).
    :param seed: run seed (SB3's seed; training episode ``k`` is reset with
        :func:`~lfd_torch.rl.episodes.episode_seed` ``(seed, k)``).
    :param name: the method name in the records.

    After :meth:`learn`: :attr:`model` (the SB3 :class:`SAC`, whose ``update_history`` holds every
    gradient step's losses) and the :class:`~lfd_torch.rl.agent.SB3Agent` attributes (``records``,
    ``timing``, ``last_trace``, ``evaluation_hook``).
    """

    config_class = SACConfig
    extension_prefix = "sac"
    config: SACConfig
    model: SAC | None

    def __init__(
        self, config: SACConfig | Mapping[str, Any] | None = None, *, seed: int = 0, name: str = "sac"
    ):
        super().__init__(config, seed=seed, name=name)

    def env_requirements(self) -> EnvRequirements:
        """Seed 003's MDP: desired-wrench actions, the 7-d hole-frame state."""
        return EnvRequirements(action_mode="force", env_kwargs={"observation_mode": "hole_state"})

    def _make_model(self, env: gym.Env) -> SAC:
        """:class:`SAC` on the tracked env in SB3's ``Monitor`` (and :class:`ScaledObservation` with
        ``observation_scale``)."""
        env_sb3: gym.Env = Monitor(self.tracker)
        if self.config.observation_scale is not None:
            env_sb3 = ScaledObservation(env_sb3, self.config.observation_scale)
        return SAC("MlpPolicy", env_sb3, seed=self.seed, verbose=0, **self.config.sb3_kwargs())

    def policy_input(self, obs: np.ndarray) -> np.ndarray:
        """The observation times ``observation_scale`` (when set): the deterministic actor's action
        (tanh of the Gaussian mean) is taken on it."""
        if self.config.observation_scale is not None:
            obs = obs * np.asarray(self.config.observation_scale)
        return obs

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """``critic_losses.png`` (seed 003 Fig. 7, every gradient step of the run) and
        ``episode_traces.png`` (Fig. 10, one evaluation episode)."""
        from lfd_torch.rl.plots import plot_critic_losses, plot_evaluation_traces

        out = Path(output_dir)
        paths = plot_evaluation_traces(traces, out / "episode_traces.png", self.name)
        if self.model is not None and self.model.update_history["q1_loss"]:
            paths.append(
                plot_critic_losses(
                    {f"{self.name} seed {self.seed}": self.model.update_history},
                    out / "critic_losses.png",
                    title=f"{self.name}, seed {self.seed}: critic losses",
                )
            )
        return paths

    def _extensions(self) -> dict[str, Any]:
        """``sac_update_rounds``: the losses as means per update round (one round =
        ``gradient_steps`` updates after an episode; every step's values are in the run's
        TensorBoard / CSV logs and the checkpoint); :meth:`run_extensions` adds the per-episode
        wall-time split and the config."""
        rounds: dict[str, list[float]] = {}
        if self.model is not None and self.config.gradient_steps > 0:
            g = self.config.gradient_steps
            for k, v in self.model.update_history.items():
                rounds[k] = [float(np.mean(v[i : i + g])) for i in range(0, len(v), g)]
        return {"sac_update_rounds": rounds}

    def _checkpoint_extra(self) -> dict[str, Any]:
        """Every gradient step's losses (``updates``)."""
        assert self.model is not None
        return {
            "updates": {k: torch.tensor(v, dtype=torch.float64) for k, v in self.model.update_history.items()}
        }

    def _restore_extra(self, agent_state: Mapping[str, Any]) -> None:
        assert self.model is not None
        up = agent_state["updates"]
        self.model.update_history = {k: [float(x) for x in up[k].tolist()] for k in UPDATE_KEYS}
