"""Episode bookkeeping for agents that train inside a library's loop (SB3's ``collect_rollouts``).

:class:`EpisodeTracker` wraps the training env: it seeds every reset from the episode index (so an
interrupted run that resumes at episode ``k`` starts that episode exactly as an uninterrupted run
does, without saving the env's generator), times the env steps, and at the last step of each episode
puts an ``info["episode_summary"]`` (return, steps, success, failure reason, executed path length,
simulated duration, peak force, final insertion depth) that a callback turns into the training record.
It also keeps the per-step traces of the episode that just ended (:attr:`last_trace`: wrench, depth,
actions -- seed 003 Fig. 10).
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["EpisodeTracker", "episode_seed"]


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
        self._trace: dict[str, list] = {"time": [], "wrench": [], "depth": [], "action": [], "reward": []}
        if obs is not None:
            self._trace["time"].append(float(info.get("time", 0.0)))
            self._trace["wrench"].append(self._wrench(info))
            self._trace["depth"].append(float(info.get("insertion_depth", np.nan)))

    def _ee_position(self) -> np.ndarray | None:
        drv = getattr(self.env.unwrapped, "driver", None)
        return None if drv is None else drv.ee_pose()[0]

    def _wrench(self, info: dict[str, Any]) -> np.ndarray:
        u = self.env.unwrapped
        if hasattr(u, "hole_wrench"):
            return np.asarray(u.hole_wrench(), float)
        return np.asarray(info.get("wrench", np.full(6, np.nan)), float)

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
        tr = self._trace
        tr["time"].append(float(info.get("time", np.nan)))
        tr["wrench"].append(self._wrench(info))
        tr["depth"].append(float(info.get("insertion_depth", np.nan)))
        tr["action"].append(np.asarray(action, float))
        tr["reward"].append(float(reward))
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
            self.last_trace = {k: np.asarray(v) for k, v in tr.items()}
        return obs, reward, terminated, truncated, info
