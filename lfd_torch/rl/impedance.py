"""Seed 003's "pure impedance control" baseline: a fixed desired force through the admittance controller.

In seed 003 sec. 5.2 (Table 2) the baseline executes the insertion with the impedance controller of eq. 3
alone: the desired contact force ``f_d`` is constant, no learning. On ``lfd_torch/PegInHole-v0`` (action
mode ``"force"``) that is a constant action; the default presses 25 N along the hole axis with no
lateral force or moment (the middle of seed 003's ``f_z`` range [20, 30] N).

It lives with the RL agents (not under :mod:`lfd_torch.policies`, the LfD policies that plan from
demonstrations) because it is the RL comparison's baseline on the same MDP: same env requirements,
same action space, no plan, no demonstrations. It is a :class:`lfd_torch.eval.method.Method`: nothing to
learn, every episode through :func:`~lfd_torch.eval.rollout.run_episode`; it keeps each episode's
wrench / depth traces (:meth:`episode_trace`) for seed 003 Fig. 10 (:meth:`run_plots`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfd_torch.eval.method import EnvRequirements, EpisodeContext, Method, Observation
from lfd_torch.rl.episodes import EvaluationTraces, TraceRecorder

__all__ = ["ImpedanceConfig", "ImpedanceBaseline"]


@dataclass(frozen=True)
class ImpedanceConfig:
    """:param desired_wrench: the constant ``f_d = [f_x, f_y, f_z, m_x, m_y]`` (N, Nm) in the hole frame,
    environment-on-part convention (pressing into the hole is ``f_z > 0``)."""

    desired_wrench: tuple[float, float, float, float, float] = (0.0, 0.0, 25.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        w = np.asarray(self.desired_wrench, dtype=np.float64)
        if w.shape != (5,) or not np.all(np.isfinite(w)):
            raise ValueError(
                f"desired_wrench must be 5 finite numbers [fx, fy, fz, mx, my], got {self.desired_wrench!r}"
            )
        object.__setattr__(self, "desired_wrench", tuple(float(x) for x in w))


class ImpedanceBaseline(EvaluationTraces, Method):
    """Constant desired force (see the module docstring).

    :param config: :class:`ImpedanceConfig` or a mapping of its fields.
    :param name: the method name in the records.
    """

    def __init__(self, config: ImpedanceConfig | Mapping[str, Any] | None = None, *, name: str = "impedance"):
        if config is None:
            config = ImpedanceConfig()
        elif isinstance(config, Mapping):
            config = ImpedanceConfig(**dict(config))
        elif not isinstance(config, ImpedanceConfig):
            raise TypeError(f"config must be an ImpedanceConfig or a mapping, got {type(config).__name__}")
        self.config = config
        self.name = str(name)
        self._action = np.asarray(config.desired_wrench, dtype=np.float64)
        self._trace = TraceRecorder()
        self._env: Any = None

    def env_requirements(self) -> EnvRequirements:
        """Seed 003's MDP: desired-wrench actions, the 7-d hole-frame state."""
        return EnvRequirements(action_mode="force", env_kwargs={"observation_mode": "hole_state"})

    def reset(self, context: EpisodeContext) -> None:
        """Check that the fixed wrench is an action of the episode's env; start the episode's traces.

        :raises ValueError: ``desired_wrench`` lies outside ``context.env.action_space``.
        """
        space = context.env.action_space
        if not space.contains(self._action):
            raise ValueError(
                f"desired_wrench {self.config.desired_wrench} is outside the env's action space "
                f"[{space.low.tolist()}, {space.high.tolist()}]"
            )
        self._env = context.env
        self._trace.start(context.env, context.observation.info)

    def act(self, observation: Observation) -> np.ndarray:
        """The constant desired wrench (5,)."""
        return self._action.copy()

    def run_plots(self, output_dir: Path, traces: Mapping[str, Sequence[Any]]) -> list[Path]:
        """``episode_traces.png``: one evaluation episode's force / moment / depth (seed 003 Fig. 10)."""
        from lfd_torch.rl.plots import plot_evaluation_traces

        return plot_evaluation_traces(traces, Path(output_dir) / "episode_traces.png", self.name)
