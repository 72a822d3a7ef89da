"""A small non-LfD method FOR THE TESTS ONLY: the PCB env's ``"delta"`` actions, with a training loop.

It moves the end effector straight down by ``speed`` (a fraction of the env's delta scale) per step for
``n_steps`` steps and then says it is done. ``learn`` rolls out ``budget.episodes`` training episodes
through the same :func:`~lfd_torch.eval.rollout.run_episode` (as a correction method does), halving
``n_steps`` after each, and returns their records (``stage="train"``). Every hook call is counted, so
the tests can check what the runners call and when.
"""

from __future__ import annotations

import numpy as np

from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.method import Budget, EnvRequirements, EpisodeContext, Method, Observation, Transition
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.eval.rollout import run_episode


class DeltaDown(Method):
    name = "delta_down"

    def __init__(self, n_steps: int = 20, speed: float = 0.2) -> None:
        self.n_steps = int(n_steps)
        self.speed = float(speed)
        self.calls = {"reset": 0, "act": 0, "observe": 0, "end_episode": 0}
        self.contexts: list[EpisodeContext] = []
        self.transitions: list[Transition] = []
        self.records: list[EpisodeRecord] = []

    def env_requirements(self) -> EnvRequirements:
        return EnvRequirements(action_mode="delta")

    def learn(self, env_factory, demonstrations, budget: Budget, callbacks=()):
        env = env_factory()
        out = []
        try:
            for i in range(int(budget.episodes or 0)):
                spec = EpisodeSpec("train", i, 77 + i)
                rec = run_episode(env, self, spec, seed=0, stage="train").record
                out.append(rec)
                for cb in callbacks:
                    cb(rec)
                self.n_steps = max(1, self.n_steps // 2)
        finally:
            env.close()
        return out

    def reset(self, context: EpisodeContext) -> None:
        self.calls["reset"] += 1
        self.contexts.append(context)
        self._k = 0
        self._shape = context.env.action_space.shape

    def act(self, observation: Observation) -> np.ndarray:
        self.calls["act"] += 1
        self._k += 1
        a = np.zeros(self._shape)
        a[2] = -self.speed
        return a

    @property
    def done(self) -> bool:
        return self._k >= self.n_steps

    def diagnostics(self) -> dict[str, float]:
        return {"k": float(self._k)}

    def observe(self, transition: Transition) -> None:
        self.calls["observe"] += 1
        self.transitions.append(transition)

    def end_episode(self, record: EpisodeRecord) -> None:
        self.calls["end_episode"] += 1
        self.records.append(record)

    def episode_metrics(self) -> dict[str, float]:
        return {"commanded_steps": float(self._k)}
