"""Episode bookkeeping for agents that train inside a library's loop (SB3's ``collect_rollouts``).

:class:`EpisodeTracker` wraps the training env: it seeds every reset from the episode index (so an
interrupted run that resumes at episode ``k`` starts that episode exactly as an uninterrupted run
does, without saving the env's generator), times the env steps, and at the last step of each episode
puts an ``info["episode_summary"]`` (return, steps, success, failure reason, executed path length,
simulated duration, peak force, final insertion depth) that a callback turns into the training record.
It also keeps the per-step traces of the episode that just ended (:attr:`last_trace`: wrench, depth,
actions -- seed 003 Fig. 10).

:func:`training_record` is the one place that turns such a summary into a training
:class:`~lfd_torch.eval.results.EpisodeRecord` (``stage="train"``); :class:`TraceRecorder` is the one
per-step trace of the wrench / depth / actions, used by the tracker (training episodes inside SB3's
loop) and by the agents' ``observe`` hook (evaluation episodes through
:func:`~lfd_torch.eval.rollout.run_episode`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from lfd_torch.eval.results import EpisodeRecord

__all__ = ["EpisodeTracker", "TraceRecorder", "episode_seed", "training_record"]


def training_record(
    summary: Mapping[str, Any], *, method: str, seed: int, condition: str = "train"
) -> EpisodeRecord:
    """One training episode's :class:`~lfd_torch.eval.results.EpisodeRecord` (``stage="train"``) from
    an :class:`EpisodeTracker` summary (``info["episode_summary"]``).

    ``metrics``: ``final_depth`` [m] and ``peak_moment`` [Nm]; ``extras``: ``failure_detail``.
    """
    return EpisodeRecord(
        method=str(method),
        condition=str(condition),
        seed=int(seed),
        episode=int(summary["episode"]),
        success=bool(summary["success"]),
        failure_reason=str(summary["failure_reason"]),
        executed_path_length=float(summary["executed_path_length"]),
        duration_s=float(summary["duration_s"]),
        peak_force=float(summary["peak_force"]),
        stage="train",
        episode_return=float(summary["return"]),
        n_steps=int(summary["n_steps"]),
        metrics={"final_depth": float(summary["final_depth"]), "peak_moment": float(summary["peak_moment"])},
        extras={"failure_detail": str(summary.get("failure_detail", ""))},
    )


def _hole_wrench(env: gym.Env, info: Mapping[str, Any]) -> np.ndarray:
    """The contact wrench (6,) in the hole frame when the task has one, else ``info["wrench"]``."""
    u = env.unwrapped
    if hasattr(u, "hole_wrench"):
        return np.asarray(u.hole_wrench(), float)
    return np.asarray(info.get("wrench", np.full(6, np.nan)), float)


class TraceRecorder:
    """Per-step traces of one episode (seed 003 Fig. 10): ``time`` (T+1,) [s], ``wrench`` (T+1, 6)
    [N, Nm], ``depth`` (T+1,) [m] (``info["insertion_depth"]``), ``action`` (T, A), ``reward`` (T,)."""

    def __init__(self) -> None:
        self._tr: dict[str, list] = {k: [] for k in ("time", "wrench", "depth", "action", "reward")}

    def start(self, env: gym.Env, info: Mapping[str, Any]) -> None:
        """Begin an episode at its reset (``info`` of the reset)."""
        self._tr = {k: [] for k in ("time", "wrench", "depth", "action", "reward")}
        self._point(env, info)

    def _point(self, env: gym.Env, info: Mapping[str, Any]) -> None:
        self._tr["time"].append(float(info.get("time", 0.0 if not self._tr["time"] else np.nan)))
        self._tr["wrench"].append(_hole_wrench(env, info))
        self._tr["depth"].append(float(info.get("insertion_depth", np.nan)))

    def step(self, env: gym.Env, action: Any, reward: float, info: Mapping[str, Any]) -> None:
        """Record one env step (after ``env.step``)."""
        self._point(env, info)
        self._tr["action"].append(np.asarray(action, float))
        self._tr["reward"].append(float(reward))

    def arrays(self) -> dict[str, np.ndarray]:
        """The traces so far as arrays."""
        return {k: np.asarray(v) for k, v in self._tr.items()}


def episode_seed(seed: int, episode: int) -> int:
    """Reset seed of training episode ``episode`` of a run with seed ``seed`` (distinct per run and
    episode, below 2**31)."""
    return (int(seed) * 1_000_003 + int(episode)) % (2**31 - 1)


class EpisodeTracker(gym.Wrapper):
    """Seeded resets, per-episode summaries and traces (see the module docstring).

    :param env: the training env (an :class:`~lfd_torch.sim.tasks.base.AssemblyEnv` or a wrapper of one).
    :param seed: the run seed; episode ``k`` is reset with :func:`episode_seed` ``(seed, k)``.
    :param first_episode: index of the next episode (a resumed run starts there).
    :param reset_options: options passed to every training reset (e.g. a fixed initial error).
    """

    def __init__(
        self,
        env: gym.Env,
        seed: int,
        first_episode: int = 0,
        reset_options: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(env)
        self.seed = int(seed)
        self.next_episode = int(first_episode)
        self.reset_options = dict(reset_options or {})
        self.env_time_s = 0.0  # wall time inside env.step / env.reset since construction
        self.last_trace: dict[str, np.ndarray] = {}
        self._begin(None, {})

    def _begin(self, obs: Any, info: dict[str, Any]) -> None:
        self._ret = 0.0
        self._n = 0
        self._path = 0.0
        self._p_prev = self._ee_position()
        self._trace = TraceRecorder()
        if obs is not None:
            self._trace.start(self.env, info)

    def _ee_position(self) -> np.ndarray | None:
        drv = getattr(self.env.unwrapped, "driver", None)
        return None if drv is None else drv.ee_pose()[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset episode :attr:`next_episode` with its own seed (the ``seed`` argument is ignored:
        SB3 passes its run seed to the first reset only)."""
        t0 = time.perf_counter()
        opts = dict(self.reset_options)
        opts.update(options or {})
        self.episode = self.next_episode
        self.next_episode += 1
        obs, info = self.env.reset(seed=episode_seed(self.seed, self.episode), options=opts or None)
        self.env_time_s += time.perf_counter() - t0
        self._begin(obs, info)
        return obs, info

    def step(self, action):
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.env_time_s += time.perf_counter() - t0
        self._ret += float(reward)
        self._n += 1
        p = self._ee_position()
        if p is not None and self._p_prev is not None:
            self._path += float(np.linalg.norm(p - self._p_prev))
        self._p_prev = p
        self._trace.step(self.env, action, reward, info)
        if terminated or truncated:
            info = dict(info)
            info["episode_summary"] = {
                "episode": self.episode,
                "return": self._ret,
                "n_steps": self._n,
                "success": bool(info.get("success", False)),
                "failure_reason": str(info.get("failure_reason", "none")),
                "failure_detail": str(info.get("failure_detail", "")),
                "executed_path_length": self._path,
                "duration_s": float(info.get("time", np.nan)),
                "peak_force": float(info.get("max_force", np.nan)),
                "peak_moment": float(info.get("max_moment", np.nan)),
                "final_depth": float(info.get("insertion_depth", np.nan)),
            }
            self.last_trace = self._trace.arrays()
        return obs, reward, terminated, truncated, info


class EvaluationTraces:
    """Mixin of the peg agents (:class:`~lfd_torch.rl.sac.SACAgent`, the impedance baseline): the
    :meth:`~lfd_torch.eval.method.Method.observe` / ``episode_trace`` hooks that record each
    ``run_episode`` episode's wrench / depth traces in ``self._trace`` (a :class:`TraceRecorder` the
    agent starts in its ``reset``, with ``self._env`` set to the episode's env). SAC's training
    transitions reach the replay buffer inside SB3's loop, not here."""

    _trace: TraceRecorder
    _env: Any

    def observe(self, transition: Any) -> None:
        """Record the step's wrench and depth (Fig. 10)."""
        if self._env is not None:
            self._trace.step(
                self._env, transition.action, transition.reward, transition.next_observation.info
            )

    def episode_trace(self) -> dict[str, Any]:
        """The last episode's traces (:class:`TraceRecorder`)."""
        return self._trace.arrays()
