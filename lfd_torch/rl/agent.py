"""What every stable-baselines3 agent of the project shares: its run settings, its life cycle as an
experiment method and the stop at an episode boundary.

* :class:`AgentConfig` -- the frozen config base: the run settings (device, threads, logs, progress,
  checkpoints, resume, evaluation period), the checks of the hyper-parameters every off-policy agent
  has (``batch_size``, ``buffer_size``, ``hidden_sizes``, ``gradient_steps``, ``learning_starts``,
  ``tau``, ``gamma``; the subclass declares them with its paper's defaults), :meth:`~AgentConfig.from_mapping`
  (partial overrides keep the defaults; unknown keys raise) and :meth:`~AgentConfig.hyper_parameters`
  (what a checkpoint must agree on to be resumed). Error messages name the subclass
  (``SACConfig.tau must be in (0, 1], got 0.0``).
* :class:`StopAtEpisodeBoundary` -- a mixin of the SB3 algorithm: when :attr:`stop_requested` is set
  (by the episode callback at the end of the episode that spends the budget) SB3 still runs that
  episode's updates, then ``collect_rollouts`` announces the boundary (``callback.on_rollout_start()``:
  checkpoint, evaluation) and ends the training loop without another env step, which SB3's own
  ``on_step -> False`` cannot (it skips the last episode's updates).
* :class:`SB3Agent` -- the experiment method (a :class:`lfd_torch.eval.method.Method`): ``learn``
  runs SB3's own loop and turns each finished training episode into one
  :class:`~lfd_torch.eval.results.EpisodeRecord` (``stage="train"``,
  :func:`lfd_torch.rl.episodes.training_record`); progress bar over episodes, SB3 logger to CSV +
  TensorBoard, a periodic evaluation hook (the runner's ``evaluate``, through ``run_episode``), the
  per-episode wall-time split, tensor-only checkpoints (:mod:`lfd_torch.rl.checkpoint`) and resume; in
  an experiment, logs and checkpoints go to the run directory (:meth:`SB3Agent.begin_run`). ``act`` is
  the deterministic actor on :meth:`SB3Agent.policy_input` of the observation.

A subclass names its :attr:`~SB3Agent.config_class` and :attr:`~SB3Agent.extension_prefix` and writes
what is its own: :meth:`~SB3Agent._make_model` (wrappers and the SB3 model),
:meth:`~lfd_torch.eval.method.Method.env_requirements`, :meth:`~SB3Agent.policy_input`, and the hooks
:meth:`~SB3Agent.annotate_record`, :meth:`~SB3Agent._extensions`,
:meth:`~SB3Agent._checkpoint_extra` / :meth:`~SB3Agent._restore_extra` (its part of the checkpoint).
The agents: :class:`lfd_torch.rl.sac.SACAgent`, :class:`lfd_torch.rl.ddpg.DDPGAgent`,
:class:`lfd_torch.rl.model_accelerated.SACGPAgent` (a :class:`~lfd_torch.rl.sac.SACAgent`).
"""

from __future__ import annotations

import json
import time
from abc import abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.type_aliases import RolloutReturn

from lfd_torch.eval.method import (
    Budget,
    EpisodeContext,
    Method,
    Observation,
    RecordCallback,
    RunContext,
)
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.rl.checkpoint import algorithm_state, load_algorithm_state, load_checkpoint, save_checkpoint
from lfd_torch.rl.episodes import EpisodeTracker, EvaluationTraces, TraceRecorder, training_record

__all__ = ["AgentConfig", "RUN_FIELDS", "SB3Agent", "StopAtEpisodeBoundary", "config_from_mapping"]

_C = TypeVar("_C")

#: config fields that do not change training (logging, progress, paths, resume, evaluation period):
#: a checkpoint written with other values of these can be resumed
RUN_FIELDS = frozenset(
    {"log_dir", "log_formats", "progress", "checkpoint_dir", "checkpoint_every", "resume", "eval_every"}
)


def config_from_mapping(cls: type[_C], overrides: Mapping[str, Any] | None = None) -> _C:
    """The dataclass ``cls``'s defaults with ``overrides`` applied (a partial override keeps the other
    defaults; the caller's mapping is not changed); unknown keys raise ``TypeError``, naming them."""
    overrides = dict(overrides or {})
    names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise TypeError(f"unknown {cls.__name__} option(s) {unknown}; known: {sorted(names)}")
    return replace(cls(), **overrides)  # type: ignore[type-var]


@dataclass(frozen=True)
class AgentConfig:
    """Run settings of an SB3 agent and the checks every off-policy agent's config shares.

    The subclass declares the hyper-parameters (with its paper's defaults), among them
    ``batch_size``, ``buffer_size``, ``hidden_sizes``, ``gradient_steps``, ``learning_starts``,
    ``tau`` and ``gamma``, which are checked here (:attr:`AT_LEAST_ONE` / :attr:`AT_LEAST_ZERO` name
    the integers, a subclass adds its own to them); its ``__post_init__`` calls this one first.

    :param device: torch device of the networks; :param torch_threads: torch CPU threads (1 per job).
    :param log_dir: folder of SB3's CSV / TensorBoard logs (None: no log files);
        :param log_formats: SB3 logger formats.
    :param progress: tqdm progress bar over the training episodes.
    :param checkpoint_dir: folder of ``last.pt`` (None: no checkpoints); :param checkpoint_every:
        episodes between checkpoints (the last episode always writes one);
        :param resume: continue from ``checkpoint_dir/last.pt`` when it exists.
    :param eval_every: training episodes between calls of :attr:`SB3Agent.evaluation_hook` (0: never).
    """

    #: integer settings that must be >= 1 (``torch_threads`` is always checked too)
    AT_LEAST_ONE: ClassVar[tuple[str, ...]] = ("batch_size", "buffer_size")
    #: integer settings that must be >= 0 (``checkpoint_every``, ``eval_every`` are always checked too)
    AT_LEAST_ZERO: ClassVar[tuple[str, ...]] = ("gradient_steps", "learning_starts")

    device: str = "cpu"
    torch_threads: int = 1
    log_dir: str | None = None
    log_formats: tuple[str, ...] = ("csv", "tensorboard")
    progress: bool = True
    checkpoint_dir: str | None = None
    checkpoint_every: int = 1
    resume: bool = True
    eval_every: int = 0

    if TYPE_CHECKING:  # the subclass declares these fields (with its paper's defaults)
        batch_size: int
        buffer_size: int
        hidden_sizes: tuple[int, ...]
        gradient_steps: int
        learning_starts: int
        tau: float
        gamma: float

    def __post_init__(self) -> None:
        name = type(self).__name__
        object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))
        object.__setattr__(self, "log_formats", tuple(str(f) for f in self.log_formats))
        for f in (*self.AT_LEAST_ONE, "torch_threads"):
            if int(getattr(self, f)) < 1:
                raise ValueError(f"{name}.{f} must be >= 1, got {getattr(self, f)!r}")
        for f in (*self.AT_LEAST_ZERO, "checkpoint_every", "eval_every"):
            if int(getattr(self, f)) < 0:
                raise ValueError(f"{name}.{f} must be >= 0, got {getattr(self, f)!r}")
        hidden = self.hidden_sizes
        if not hidden or min(hidden) < 1:
            raise ValueError(f"{name}.hidden_sizes must be positive layer widths, got {hidden}")
        for f in ("tau", "gamma"):
            if not (0.0 < getattr(self, f) <= 1.0):
                raise ValueError(f"{name}.{f} must be in (0, 1], got {getattr(self, f)}")

    @classmethod
    def from_mapping(cls: type[_C], overrides: Mapping[str, Any] | None = None) -> _C:
        """Defaults with ``overrides`` applied (unknown keys raise, naming them)."""
        return config_from_mapping(cls, overrides)

    def hyper_parameters(self) -> dict[str, Any]:
        """The settings that change training: all but :data:`RUN_FIELDS`."""
        return {k: v for k, v in asdict(self).items() if k not in RUN_FIELDS}


class StopAtEpisodeBoundary:
    """Mixin of an SB3 off-policy algorithm (before it in the bases): training ends at the episode
    boundary after the last episode's updates once :attr:`stop_requested` is set (module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.stop_requested = False
        super().__init__(*args, **kwargs)

    def collect_rollouts(self, env, callback, train_freq, replay_buffer, action_noise=None, learning_starts=0,
                         log_interval=None) -> RolloutReturn:  # fmt: skip
        """SB3's ``collect_rollouts``, unless :attr:`stop_requested`: then the boundary after the last
        episode's updates is announced (``callback.on_rollout_start()``: checkpoint, evaluation) and
        training ends without another env step."""
        if self.stop_requested:
            callback.on_rollout_start()
            return RolloutReturn(0, 0, continue_training=False)
        return super().collect_rollouts(  # type: ignore[misc]
            env,
            callback=callback,
            train_freq=train_freq,
            replay_buffer=replay_buffer,
            action_noise=action_noise,
            learning_starts=learning_starts,
            log_interval=log_interval,
        )


class _EpisodeCallback(BaseCallback):
    """Turns each finished training episode into a record; budget, logging, progress, boundaries."""

    def __init__(self, agent: SB3Agent, budget: Budget, callbacks: Sequence[RecordCallback]) -> None:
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
        a.annotate_record(rec)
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
        # the row is in the checkpoint, its checkpoint time is not yet known there (NaN in a resumed
        # run's restored rows; set here once the checkpoint is written)
        row["checkpoint_s"] = float("nan")
        a.timing.append(row)
        t_ck = time.perf_counter()
        if cfg.checkpoint_dir is not None and (
            (cfg.checkpoint_every > 0 and n % cfg.checkpoint_every == 0) or self.model.stop_requested
        ):
            a.save_checkpoint()
        row["checkpoint_s"] = time.perf_counter() - t_ck
        self._env_s0 = a.tracker.env_time_s
        self._t_rollout_start = time.perf_counter()
        self._t_done = None

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class SB3Agent(EvaluationTraces, Method):
    """An SB3 off-policy agent as an experiment method (see the module docstring).

    :param config: a :attr:`config_class` or a mapping of its fields (partial overrides keep defaults).
    :param seed: run seed (SB3's seed; training episode ``k`` is reset with
        :func:`~lfd_torch.rl.episodes.episode_seed` ``(seed, k)``).
    :param name: the method name in the records.

    After :meth:`learn`: :attr:`model` (the SB3 algorithm), :attr:`records` (training records),
    :attr:`timing` (per-episode wall-time split: env, policy, logging, update, evaluation,
    checkpoint [s]), :attr:`last_trace` (traces of the last training episode), and
    :attr:`evaluation_hook` -- a callable ``(agent, episodes_done)`` called every ``config.eval_every``
    training episodes (between episodes, after the updates); :meth:`begin_run` sets it to the runner's
    ``evaluate`` (evaluation episodes through ``run_episode``), whose success rate and return also go
    to the logger (``eval/success``, ``eval/return``).
    """

    #: the config dataclass (an :class:`AgentConfig`)
    config_class: ClassVar[type[AgentConfig]]
    #: prefix of the :meth:`run_extensions` keys (``<prefix>_timing``, ``<prefix>_config``)
    extension_prefix: ClassVar[str]

    def __init__(self, config: AgentConfig | Mapping[str, Any] | None = None, *, seed: int = 0, name: str):
        cls = self.config_class
        if config is None or isinstance(config, Mapping):
            config = cls.from_mapping(config)
        elif not isinstance(config, cls):
            raise TypeError(f"config must be a {cls.__name__} or a mapping, got {type(config).__name__}")
        self.config = config
        self.seed = int(seed)
        self.name = str(name)
        self.model: Any = None
        self.tracker: EpisodeTracker | None = None  # type: ignore[assignment]
        self.records: list[EpisodeRecord] = []
        self.timing: list[dict[str, float]] = []
        self.last_trace: dict[str, np.ndarray] = {}
        self.evaluation_hook: Callable[[Any, int], None] | None = None
        self.resumed_from: int | None = None
        self._trace = TraceRecorder()
        self._env: Any = None

    # ------------------------------------------------------------------ what a subclass writes
    @abstractmethod
    def _make_model(self, env: gym.Env) -> OffPolicyAlgorithm:
        """The SB3 model on :attr:`tracker` (which wraps ``env``), with the subclass's wrappers."""

    def policy_input(self, obs: np.ndarray) -> np.ndarray:
        """What the networks see of an env observation (default: the observation itself)."""
        return obs

    def annotate_record(self, rec: EpisodeRecord) -> None:
        """Add to a new training record before the callbacks see it (default: nothing)."""

    def _extensions(self) -> dict[str, Any]:
        """The subclass's :meth:`run_extensions` entries (before the timing and the config)."""
        return {}

    def _checkpoint_extra(self) -> dict[str, Any]:
        """The subclass's part of the checkpoint's ``agent`` entry (tensors / plain data)."""
        return {}

    def _restore_extra(self, agent_state: Mapping[str, Any]) -> None:
        """Restore :meth:`_checkpoint_extra` from the checkpoint's ``agent`` entry (model built)."""

    def _before_training(self, resumed: bool) -> None:
        """Called in :meth:`learn` after the model is built (and restored when ``resumed``), before
        the first env step (default: nothing; e.g. filling a demonstration buffer in a fresh run)."""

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

            def hook(agent: SB3Agent, n_done: int) -> None:
                recs = evaluate(n_done)
                if recs and agent.model is not None:
                    agent.model.logger.record("eval/success", float(np.mean([r.success for r in recs])))
                    agent.model.logger.record("eval/return", float(np.mean([r.episode_return for r in recs])))

            self.evaluation_hook = hook

    def build(self, env: gym.Env) -> Any:
        """The SB3 model for ``env`` (the env is wrapped in :class:`EpisodeTracker`, then as
        :meth:`_make_model` says); also sets :attr:`model` and :attr:`tracker`."""
        torch.set_num_threads(self.config.torch_threads)
        self.tracker = EpisodeTracker(env, seed=self.seed)
        self.model = self._make_model(env)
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
        :param demonstrations: unused (the agents learn from scratch).
        :param budget: episodes / env steps / wall seconds; stops at the end of the episode that
            reaches any of them (after that episode's updates). Unlimited budgets need a limit.
        :param callbacks: called with each new training record (after :meth:`annotate_record`;
            records restored from a checkpoint are not passed again).
        :returns: all training records of the run, restored ones first.
        """
        budget = budget or Budget()
        if budget.episodes is None and budget.env_steps is None and budget.wall_s is None:
            raise ValueError(
                f"{type(self).__name__}.learn needs a finite budget (episodes, env_steps or wall_s)"
            )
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
            self._before_training(resumed)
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
        """Nothing to plan: the agent acts from the current state (the episode's traces start here)."""
        if self.model is None:
            raise RuntimeError(
                f"{type(self).__name__}.reset: no trained model (call learn() or load_checkpoint() first)"
            )
        self._env = context.env
        self._trace.start(context.env, context.observation.info)

    def act(self, observation: Observation | np.ndarray) -> np.ndarray:
        """The deterministic actor's action on :meth:`policy_input` of the observation (SB3's
        ``predict``), in the env's action units."""
        if self.model is None:
            raise RuntimeError(
                f"{type(self).__name__}.act: no trained model (call learn() or load_checkpoint() first)"
            )
        obs = np.asarray(getattr(observation, "obs", observation), dtype=np.float64)
        action, _ = self.model.predict(self.policy_input(obs), deterministic=True)
        return np.asarray(action, dtype=np.float64)

    def run_extensions(self) -> dict[str, Any]:
        """Run-level data for ``results.json``: the subclass's entries (:meth:`_extensions`), the
        per-episode wall-time split (``<prefix>_timing``) and the config (``<prefix>_config``)."""
        p = self.extension_prefix
        return {**self._extensions(), f"{p}_timing": list(self.timing), f"{p}_config": asdict(self.config)}

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path: str | Path | None = None) -> Path:
        """Write the full training state (tensors only) to ``path`` (default :attr:`checkpoint_path`)."""
        me = type(self).__name__
        if self.model is None:
            raise RuntimeError(f"{me}.save_checkpoint: nothing to save (no model)")
        path = Path(path) if path is not None else self.checkpoint_path
        if path is None:
            raise ValueError(f"{me}.save_checkpoint: no path and no config.checkpoint_dir")
        state = {
            "algorithm": algorithm_state(self.model),
            "agent": {
                "name": self.name,
                "seed": self.seed,
                "config": json.dumps(asdict(self.config)),
                "records": json.dumps([r.as_dict() for r in self.records]),
                "timing": json.dumps(self.timing),
                **self._checkpoint_extra(),
            },
        }
        return save_checkpoint(path, state)

    def load_checkpoint(self, path: str | Path, env: gym.Env | None = None) -> None:
        """Restore a :meth:`save_checkpoint` (weights-only load). Builds the model on ``env`` first
        when none exists (e.g. to evaluate a trained policy in a new process). The seed and the
        hyper-parameters (:meth:`AgentConfig.hyper_parameters`) must be this agent's."""
        state = load_checkpoint(path)
        ag = state["agent"]
        if int(ag["seed"]) != self.seed:
            raise ValueError(f"checkpoint {path} is of seed {ag['seed']}, this agent has seed {self.seed}")
        saved = self.config_class(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(ag["config"]).items()}
        )
        if saved.hyper_parameters() != self.config.hyper_parameters():
            raise ValueError(
                f"checkpoint {path} was written with other hyper-parameters: {saved.hyper_parameters()}"
            )
        if self.model is None:
            if env is None:
                raise ValueError(
                    f"{type(self).__name__}.load_checkpoint: no model yet, pass the env to build it on"
                )
            self.build(env)
        assert self.model is not None and self.tracker is not None
        load_algorithm_state(self.model, state["algorithm"])
        self._restore_extra(ag)
        self.records = [EpisodeRecord.from_dict(d) for d in json.loads(ag["records"])]
        # the per-episode wall-time split of the episodes before the checkpoint (none from a checkpoint
        # written before it was saved)
        self.timing = list(json.loads(ag["timing"])) if "timing" in ag else []
        self.tracker.next_episode = len(self.records)
        self.resumed_from = len(self.records)
