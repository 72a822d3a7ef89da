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
  defaults is set explicitly).
* :class:`SACAgent`: the experiment method (a :class:`lfd_torch.eval.method.Method`): ``learn`` runs
  SB3's own loop (``collect_rollouts``, one episode, then ``gradient_steps`` updates) and turns each
  finished training episode into one :class:`~lfd_torch.eval.results.EpisodeRecord`
  (``stage="train"``, :func:`lfd_torch.rl.episodes.training_record`); ``act`` is the deterministic
  actor (the tanh-squashed mean). Progress bar over episodes, SB3 logger to CSV + TensorBoard, a
  periodic evaluation hook (the runner's ``evaluate``, through ``run_episode``), tensor-only checkpoints
  (:mod:`lfd_torch.rl.checkpoint`) and resume; in an experiment, logs and checkpoints go to the run
  directory (:meth:`SACAgent.begin_run`).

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

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import SAC as _SB3SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import ReplayBufferSamples, RolloutReturn
from stable_baselines3.common.utils import polyak_update

from lfd_torch.eval.method import (
    Budget,
    EnvRequirements,
    EpisodeContext,
    Method,
    Observation,
    RecordCallback,
    RunContext,
)
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.rl.checkpoint import algorithm_state, load_algorithm_state, load_checkpoint, save_checkpoint
from lfd_torch.rl.episodes import EpisodeTracker, EvaluationTraces, TraceRecorder, training_record

__all__ = ["SAC", "SACConfig", "SACAgent", "ScaledObservation", "UPDATE_KEYS"]

#: per-gradient-step quantities kept in :attr:`SAC.update_history`
UPDATE_KEYS = ("q1_loss", "q2_loss", "critic_loss", "actor_loss", "ent_coef", "ent_coef_loss")


class SAC(_SB3SAC):
    """SB3's SAC with its update split into hooks (see the module docstring); same constructor.

    Extra state: :attr:`update_history` (``{key: [value per gradient step]}`` for :data:`UPDATE_KEYS`)
    and :attr:`stop_requested` (set by a callback at the end of an episode: SB3 still runs that
    episode's updates, then :meth:`collect_rollouts` ends the training loop at the episode boundary,
    which SB3's own ``on_step -> False`` cannot: it skips the last episode's updates).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.update_history: dict[str, list[float]] = {k: [] for k in UPDATE_KEYS}
        self.stop_requested = False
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

    # ------------------------------------------------------------------ stopping at an episode boundary
    def collect_rollouts(self, env, callback, train_freq, replay_buffer, action_noise=None, learning_starts=0,
                         log_interval=None) -> RolloutReturn:  # fmt: skip
        """SB3's ``collect_rollouts``, unless :attr:`stop_requested`: then the boundary after the last
        episode's updates is announced (``callback.on_rollout_start()``: checkpoint, evaluation) and
        training ends without another env step."""
        if self.stop_requested:
            callback.on_rollout_start()
            return RolloutReturn(0, 0, continue_training=False)
        return super().collect_rollouts(
            env,
            callback=callback,
            train_freq=train_freq,
            replay_buffer=replay_buffer,
            action_noise=action_noise,
            learning_starts=learning_starts,
            log_interval=log_interval,
        )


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
class SACConfig:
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
    :param device: torch device of the networks; :param torch_threads: torch CPU threads (1 per job).
    :param log_dir: folder of SB3's CSV / TensorBoard logs (None: no log files);
        :param log_formats: SB3 logger formats.
    :param progress: tqdm progress bar over the training episodes.
    :param checkpoint_dir: folder of ``last.pt`` (None: no checkpoints); :param checkpoint_every:
        episodes between checkpoints (the last episode always writes one);
        :param resume: continue from ``checkpoint_dir/last.pt`` when it exists.
    :param eval_every: training episodes between calls of :attr:`SACAgent.evaluation_hook` (0: never).
    """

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
    device: str = "cpu"
    torch_threads: int = 1
    log_dir: str | None = None
    log_formats: tuple[str, ...] = ("csv", "tensorboard")
    progress: bool = True
    checkpoint_dir: str | None = None
    checkpoint_every: int = 1
    resume: bool = True
    eval_every: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))
        object.__setattr__(self, "log_formats", tuple(str(f) for f in self.log_formats))
        if self.observation_scale is not None:
            scale = tuple(float(x) for x in self.observation_scale)
            if not scale or not all(math.isfinite(x) and x > 0 for x in scale):
                raise ValueError(
                    "SACConfig.observation_scale must be positive finite factors, "
                    f"got {self.observation_scale!r}"
                )
            object.__setattr__(self, "observation_scale", scale)
        for name in ("batch_size", "buffer_size", "train_freq_episodes", "torch_threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"SACConfig.{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("gradient_steps", "learning_starts", "checkpoint_every", "eval_every"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"SACConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"SACConfig.hidden_sizes must be positive layer widths, got {self.hidden_sizes}")
        if not (0.0 < self.tau <= 1.0):
            raise ValueError(f"SACConfig.tau must be in (0, 1], got {self.tau}")
        if not (0.0 < self.gamma <= 1.0):
            raise ValueError(f"SACConfig.gamma must be in (0, 1], got {self.gamma}")
        if not (self.learning_rate > 0 and self.ent_coef_init > 0):
            raise ValueError("SACConfig.learning_rate and ent_coef_init must be > 0")
        if not math.isfinite(self.target_entropy):
            raise ValueError(f"SACConfig.target_entropy must be finite, got {self.target_entropy}")

    @classmethod
    def from_mapping(cls, overrides: Mapping[str, Any] | None = None) -> SACConfig:
        """Defaults with ``overrides`` applied (unknown keys raise, naming them)."""
        overrides = dict(overrides or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise TypeError(f"unknown SACConfig option(s) {unknown}; known: {sorted(names)}")
        return replace(cls(), **overrides)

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


class _EpisodeCallback(BaseCallback):
    """Turns each finished training episode into a record; budget, logging, progress, boundaries."""

    def __init__(self, agent: SACAgent, budget: Budget, callbacks: Sequence[RecordCallback]) -> None:
        super().__init__()
        self.agent = agent
        self.budget = budget
        self.user_callbacks = list(callbacks)
        self._t_learn0 = time.perf_counter()
        self._bar = None
        self._t_done: float | None = None
        self._t_rollout_end: float | None = None
        self._t_rollout_start = time.perf_counter()
        self._env_s0 = 0.0

    def _on_training_start(self) -> None:
        a = self.agent
        if a.config.progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(
                total=self.budget.episodes, initial=len(a.records), desc=f"{a.name} training", unit="episode"
            )
        self._env_s0 = a.tracker.env_time_s

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        if not dones[0]:
            return True
        a = self.agent
        summ = self.locals["infos"][0]["episode_summary"]
        rec = training_record(summ, method=a.name, seed=a.seed)
        a.records.append(rec)
        a.last_trace = dict(a.tracker.last_trace)
        for cb in self.user_callbacks:
            cb(rec)
        self.logger.record("episode/return", rec.episode_return)
        self.logger.record("episode/success", float(rec.success))
        self.logger.record("episode/n_steps", rec.n_steps)
        self.logger.record("episode/peak_force", rec.peak_force)
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix(ret=f"{rec.episode_return:.2f}", ok=rec.success, why=rec.failure_reason)
        n = len(a.records)
        b = self.budget
        if (
            (b.episodes is not None and n >= b.episodes)
            or (b.env_steps is not None and self.model.num_timesteps >= b.env_steps)
            or (b.wall_s is not None and time.perf_counter() - self._t_learn0 >= b.wall_s)
        ):
            self.model.stop_requested = True
        self._t_done = time.perf_counter()
        return True

    def _on_rollout_end(self) -> None:
        self._t_rollout_end = time.perf_counter()

    def _on_rollout_start(self) -> None:
        """The boundary after an episode's updates (and before the first episode)."""
        t = time.perf_counter()
        a = self.agent
        if self._t_done is None:  # before the first episode
            self._t_rollout_start = t
            return
        n = len(a.records)
        env_s = a.tracker.env_time_s - self._env_s0
        row = {
            "episode": n - 1,
            "rollout_s": self._t_done - self._t_rollout_start,
            "env_s": env_s,
            "logging_s": (self._t_rollout_end or self._t_done) - self._t_done,
            "update_s": t - (self._t_rollout_end or self._t_done),
        }
        row["policy_s"] = row["rollout_s"] - env_s
        t_eval = time.perf_counter()
        cfg = a.config
        if a.evaluation_hook is not None and cfg.eval_every > 0 and n % cfg.eval_every == 0:
            a.evaluation_hook(a, n)
        row["eval_s"] = time.perf_counter() - t_eval
        t_ck = time.perf_counter()
        if cfg.checkpoint_dir is not None and (
            (cfg.checkpoint_every > 0 and n % cfg.checkpoint_every == 0) or self.model.stop_requested
        ):
            a.save_checkpoint()
        row["checkpoint_s"] = time.perf_counter() - t_ck
        a.timing.append(row)
        self._env_s0 = a.tracker.env_time_s
        self._t_rollout_start = time.perf_counter()
        self._t_done = None

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class SACAgent(EvaluationTraces, Method):
    """SAC as an experiment method (see the module docstring).

    :param config: :class:`SACConfig` or a mapping of its fields (partial overrides keep defaults).
    :param seed: run seed (SB3's seed; training episode ``k`` is reset with
        :func:`~lfd_torch.rl.episodes.episode_seed` ``(seed, k)``).
    :param name: the method name in the records.

    After :meth:`learn`: :attr:`model` (the SB3 :class:`SAC`), :attr:`records` (training records),
    :attr:`timing` (per-episode wall-time split: env, policy, logging, update, evaluation,
    checkpoint [s]), :attr:`last_trace` (traces of the last training episode), and
    :attr:`evaluation_hook` -- a callable ``(agent, episodes_done)`` called every ``config.eval_every``
    training episodes (between episodes, after the updates); :meth:`begin_run` sets it to the runner's
    ``evaluate`` (evaluation episodes through ``run_episode``), whose success rate and return also go
    to the logger (``eval/success``, ``eval/return``).
    """

    def __init__(
        self, config: SACConfig | Mapping[str, Any] | None = None, *, seed: int = 0, name: str = "sac"
    ):
        if config is None or isinstance(config, Mapping):
            config = SACConfig.from_mapping(config)
        elif not isinstance(config, SACConfig):
            raise TypeError(f"config must be a SACConfig or a mapping, got {type(config).__name__}")
        self.config: SACConfig = config
        self.seed = int(seed)
        self.name = str(name)
        self.model: SAC | None = None
        self.tracker: EpisodeTracker | None = None  # type: ignore[assignment]
        self.records: list[EpisodeRecord] = []
        self.timing: list[dict[str, float]] = []
        self.last_trace: dict[str, np.ndarray] = {}
        self.evaluation_hook: Callable[[SACAgent, int], None] | None = None
        self.resumed_from: int | None = None
        self._trace = TraceRecorder()
        self._env: Any = None

    # ------------------------------------------------------------------ interface
    def begin_run(self, run: RunContext) -> None:
        """In an experiment: SB3's CSV / TensorBoard logs go to ``<run dir>/logs`` and the checkpoints
        to ``<run dir>/checkpoints`` unless the config names other folders (so rerunning the same
        command resumes from the last checkpoint), and the runner's ``evaluate`` becomes the
        :attr:`evaluation_hook`, called every ``run.evaluate_every`` training episodes
        (``config.eval_every``)."""
        out = Path(run.output_dir)
        cfg = self.config
        self.config = replace(
            cfg,
            log_dir=cfg.log_dir if cfg.log_dir is not None else str(out / "logs"),
            checkpoint_dir=cfg.checkpoint_dir if cfg.checkpoint_dir is not None else str(out / "checkpoints"),
        )
        if run.evaluate is not None:
            evaluate = run.evaluate
            self.config = replace(self.config, eval_every=int(run.evaluate_every))

            def hook(agent: SACAgent, n_done: int) -> None:
                recs = evaluate(n_done)
                if recs and agent.model is not None:
                    agent.model.logger.record("eval/success", float(np.mean([r.success for r in recs])))
                    agent.model.logger.record("eval/return", float(np.mean([r.episode_return for r in recs])))

            self.evaluation_hook = hook

    def env_requirements(self) -> EnvRequirements:
        """Seed 003's MDP: desired-wrench actions, the 7-d hole-frame state."""
        return EnvRequirements(action_mode="force", env_kwargs={"observation_mode": "hole_state"})

    def build(self, env: gym.Env) -> SAC:
        """The SB3 model for ``env`` (the env is wrapped in :class:`EpisodeTracker` and SB3's
        ``Monitor``); also sets :attr:`model` and :attr:`tracker`."""
        torch.set_num_threads(self.config.torch_threads)
        self.tracker = EpisodeTracker(env, seed=self.seed)
        env_sb3: gym.Env = Monitor(self.tracker)
        if self.config.observation_scale is not None:
            env_sb3 = ScaledObservation(env_sb3, self.config.observation_scale)
        self.model = SAC("MlpPolicy", env_sb3, seed=self.seed, verbose=0, **self.config.sb3_kwargs())
        if self.config.log_dir is not None:
            self.model.set_logger(configure(str(self.config.log_dir), list(self.config.log_formats)))
        return self.model

    def _continue_logs(self, n_done: int) -> None:
        """After a resume: SB3's CSV writer truncates ``progress.csv``, so the resumed part of the run
        logs to ``progress_from_episode_<n>.csv`` (TensorBoard adds a new event file either way)."""
        if self.config.log_dir is None or self.model is None:
            return
        from stable_baselines3.common.logger import Logger, make_output_format

        old = getattr(self.model, "_logger", None)
        if old is not None:
            old.close()
        formats = [
            make_output_format(f, str(self.config.log_dir), f"_from_episode_{n_done}" if f == "csv" else "")
            for f in self.config.log_formats
        ]
        self.model.set_logger(Logger(str(self.config.log_dir), formats))

    @property
    def checkpoint_path(self) -> Path | None:
        """``checkpoint_dir/last.pt`` (None without a checkpoint folder)."""
        d = self.config.checkpoint_dir
        return None if d is None else Path(d) / "last.pt"

    def learn(
        self,
        env_factory: Callable[[], gym.Env],
        demonstrations: Any = None,
        budget: Budget | None = None,
        callbacks: Sequence[RecordCallback] = (),
    ) -> list[EpisodeRecord]:
        """Train in SB3's loop until the budget is spent; returns the ordered training records.

        :param env_factory: builds the training env (the agent closes it).
        :param demonstrations: unused (SAC learns from scratch; seed 003).
        :param budget: episodes / env steps / wall seconds; stops at the end of the episode that
            reaches any of them (after that episode's updates). Unlimited budgets need a limit.
        :param callbacks: called with each new training record (records restored from a checkpoint
            are not passed again).
        :returns: all training records of the run, restored ones first.
        """
        budget = budget or Budget()
        if budget.episodes is None and budget.env_steps is None and budget.wall_s is None:
            raise ValueError("SACAgent.learn needs a finite budget (episodes, env_steps or wall_s)")
        env = env_factory()
        try:
            ck = self.checkpoint_path
            resumed = ck is not None and self.config.resume and ck.exists()
            log_dir = self.config.log_dir
            if resumed:  # keep the first part's progress.csv (SB3's CSV writer truncates on open)
                self.config = replace(self.config, log_dir=None)
            model = self.build(env)
            if resumed:
                assert ck is not None
                self.load_checkpoint(ck)
                self.config = replace(self.config, log_dir=log_dir)
                self._continue_logs(len(self.records))
            n = len(self.records)
            if budget.episodes is not None and n >= budget.episodes:
                model.stop_requested = True
            if budget.env_steps is not None and model.num_timesteps >= budget.env_steps:
                model.stop_requested = True
            cb = _EpisodeCallback(self, budget, callbacks)
            model.learn(
                total_timesteps=2**62,
                callback=cb,
                log_interval=1,
                reset_num_timesteps=not resumed,
                progress_bar=False,
            )
        finally:
            env.close()
        return list(self.records)

    def reset(self, context: EpisodeContext) -> None:
        """Nothing to plan: SAC acts from the current state (the episode's traces start here)."""
        if self.model is None:
            raise RuntimeError("SACAgent.reset: no trained model (call learn() or load_checkpoint() first)")
        self._env = context.env
        self._trace.start(context.env, context.observation.info)

    def act(self, observation: Observation | np.ndarray) -> np.ndarray:
        """The deterministic actor's action (tanh of the Gaussian mean, in the env's action units)."""
        if self.model is None:
            raise RuntimeError("SACAgent.act: no trained model (call learn() or load_checkpoint() first)")
        obs = np.asarray(getattr(observation, "obs", observation), dtype=np.float64)
        if self.config.observation_scale is not None:
            obs = obs * np.asarray(self.config.observation_scale)
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float64)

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

    def run_extensions(self) -> dict[str, Any]:
        """Run-level data for ``results.json``: the losses as means per update round (one round =
        ``gradient_steps`` updates after an episode; every step's values are in the run's
        TensorBoard / CSV logs and the checkpoint), the per-episode wall-time split and the config."""
        rounds: dict[str, list[float]] = {}
        if self.model is not None and self.config.gradient_steps > 0:
            g = self.config.gradient_steps
            for k, v in self.model.update_history.items():
                rounds[k] = [float(np.mean(v[i : i + g])) for i in range(0, len(v), g)]
        return {
            "sac_update_rounds": rounds,
            "sac_timing": list(self.timing),
            "sac_config": asdict(self.config),
        }

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path: str | Path | None = None) -> Path:
        """Write the full training state (tensors only) to ``path`` (default :attr:`checkpoint_path`)."""
        if self.model is None:
            raise RuntimeError("SACAgent.save_checkpoint: nothing to save (no model)")
        path = Path(path) if path is not None else self.checkpoint_path
        if path is None:
            raise ValueError("SACAgent.save_checkpoint: no path and no config.checkpoint_dir")
        state = {
            "algorithm": algorithm_state(self.model),
            "agent": {
                "name": self.name,
                "seed": self.seed,
                "config": json.dumps(asdict(self.config)),
                "records": json.dumps([r.as_dict() for r in self.records]),
                "updates": {
                    k: torch.tensor(v, dtype=torch.float64) for k, v in self.model.update_history.items()
                },
            },
        }
        return save_checkpoint(path, state)

    def load_checkpoint(self, path: str | Path, env: gym.Env | None = None) -> None:
        """Restore a :meth:`save_checkpoint` (weights-only load). Builds the model on ``env`` first
        when none exists (e.g. to evaluate a trained policy in a new process)."""
        state = load_checkpoint(path)
        ag = state["agent"]
        if int(ag["seed"]) != self.seed:
            raise ValueError(f"checkpoint {path} is of seed {ag['seed']}, this agent has seed {self.seed}")
        saved = SACConfig(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(ag["config"]).items()}
        )
        if _hyper(saved) != _hyper(self.config):
            raise ValueError(f"checkpoint {path} was written with other hyper-parameters: {_hyper(saved)}")
        if self.model is None:
            if env is None:
                raise ValueError("SACAgent.load_checkpoint: no model yet, pass the env to build it on")
            self.build(env)
        assert self.model is not None and self.tracker is not None
        load_algorithm_state(self.model, state["algorithm"])
        self.records = [EpisodeRecord.from_dict(d) for d in json.loads(ag["records"])]
        self.model.update_history = {k: [float(x) for x in ag["updates"][k].tolist()] for k in UPDATE_KEYS}
        self.tracker.next_episode = len(self.records)
        self.resumed_from = len(self.records)


def _hyper(cfg: SACConfig) -> dict[str, Any]:
    """The settings that change training (not logging, progress or paths)."""
    skip = {
        "log_dir",
        "log_formats",
        "progress",
        "checkpoint_dir",
        "checkpoint_every",
        "resume",
        "eval_every",
    }
    return {k: v for k, v in asdict(cfg).items() if k not in skip}
