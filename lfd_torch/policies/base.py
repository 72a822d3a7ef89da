"""The LfD policies' interface: fit, plan, track -- and the :class:`~lfd_torch.eval.method.Method` on top.

A policy is fitted on demonstrations, makes a plan from an episode's task frames, and then commands
the impedance controller at the command rate (it owns the point-by-point tracking of its plan,
online re-queries such as orientation-from-position, and safety checks such as the wrench band):

>>> policy = TwoPhasePolicy(cfg).fit(demos)          # demos: lfd_torch.data.DemonstrationSet
>>> plan = policy.plan(EpisodeFrames(initial=Pose(...), goal=Pose(...)))
>>> policy.start(plan)
>>> while True:
...     cmd = policy.command(observation)             # ImpedanceObservation -> Command
...     if cmd.done or cmd.stop_reason: break
...     driver.set_target(cmd.position, cmd.quaternion, cmd.wrench_ff); driver.set_gains(cmd.gains)

The experiments use the same policy as a :class:`~lfd_torch.eval.method.Method`: ``learn`` fits,
``reset(context)`` plans for the env's frames and starts, ``act(observation)`` returns the env's pose
action (:mod:`lfd_torch.policies.adapters` turns commands into actions and env observations into
:class:`ImpedanceObservation`), so :func:`lfd_torch.eval.rollout.run_episode` runs it like any method.

Conventions: positions in metres, world frame; quaternions (w, x, y, z); wrenches ``[f, m]`` exerted by
the environment on the held part, world axes, part weight removed (``lfd_torch.sim.robot.wrench``),
the same convention as the recorded demonstrations and the controller's feed-forward term.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from lfd_torch.data import DemonstrationSet, Pose
from lfd_torch.eval.method import Budget, EnvRequirements, EpisodeContext, Method, Observation, RecordCallback
from lfd_torch.policies.adapters import POSE_ACTION, command_to_action, impedance_observation

if TYPE_CHECKING:
    from lfd_torch.eval.results import EpisodeRecord


@dataclass(frozen=True)
class EpisodeFrames:
    """The task frames a plan is made for: the start pose and the goal (assembled) pose."""

    initial: Pose
    goal: Pose


@dataclass
class ImpedanceObservation:
    """What an LfD policy sees at a command step (made from the env's observation by
    :func:`lfd_torch.policies.adapters.impedance_observation`).

    :ivar time: seconds since the episode started.
    :ivar ee_position: (3,) measured end-effector (held part) position.
    :ivar ee_quaternion: (4,) measured orientation (w, x, y, z).
    :ivar wrench: (6,) measured contact wrench (module convention).
    """

    time: float
    ee_position: Tensor
    ee_quaternion: Tensor
    wrench: Tensor


@dataclass
class Command:
    """What the controller gets: a Cartesian impedance target, gains and a feed-forward wrench.

    :ivar position: (3,) target position.  :ivar quaternion: (4,) target orientation.
    :ivar k_pos: translational stiffness [N/m]; the other gains follow seed 000 sec. 3.2
        (``K_ori = sqrt(K_pos)``, ``D_pos = 100``, ``D_ori = 10``: :func:`lfd_torch.impedance.seed000_gains`,
        the one rule the envs' controllers apply too).
    :ivar wrench_ff: (6,) feed-forward wrench (module convention), zeros for none.
    :ivar phase: name of the phase the command belongs to (e.g. ``"approaching"``).
    :ivar waypoint: index of the plan point being tracked.
    :ivar done: the plan is finished (last point reached or timed out).
    :ivar stop_reason: set when the policy stops the motion (e.g. ``"wrench_band"``).
    :ivar gains: ``{"k_pos", "k_ori", "d_pos", "d_ori"}`` when the policy sets them (the LfD
        policies always do, ``seed000_gains(k_pos, d_pos)``); gains the env cannot apply make
        :func:`lfd_torch.policies.adapters.command_to_action` raise ``ValueError``.
    :ivar info: diagnostics for logs and results (added for the LfD policies; empty by default), e.g.
        ``band_active``, ``band_ratio`` (largest ``|v_i^T (w - w_hat)| / (beta sqrt(lambda_i))``, > 1 =
        outside the wrench band), ``n_timeouts`` (plan points advanced by the tracker's timeout).
    """

    position: Tensor
    quaternion: Tensor
    k_pos: float
    wrench_ff: Tensor = field(default_factory=lambda: torch.zeros(6, dtype=torch.float64))
    phase: str = ""
    waypoint: int = 0
    done: bool = False
    stop_reason: str | None = None
    gains: dict[str, float] | None = None
    info: dict[str, float] = field(default_factory=dict)


@dataclass
class Plan:
    """A generated reference trajectory.

    :ivar positions: (T, 3) planned positions.  :ivar quaternions: (T, 4) planned orientations.
    :ivar phase: (T,) int64 index into ``phase_names``.
    :ivar phase_names: names of the phases.
    :ivar extras: method-specific data (e.g. the cutting points of the switch strategy).
    """

    positions: Tensor
    quaternions: Tensor
    phase: Tensor
    phase_names: tuple[str, ...]
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def path_length(self) -> float:
        """Length of the planned position path [m] (seed 000 Tables 1-2's trajectory length)."""
        return float((self.positions[1:] - self.positions[:-1]).norm(dim=-1).sum())


class Policy(Method):
    """Base class of the LfD policies: a :class:`~lfd_torch.eval.method.Method` that fits on
    demonstrations, plans in :meth:`reset` and tracks its plan with impedance commands.

    Subclasses implement :meth:`fit`, :meth:`plan`, :meth:`start` and :meth:`command`; the Method side
    (``learn`` = fit, ``reset`` = plan + start, ``act`` = command -> the env's pose action through
    :mod:`lfd_torch.policies.adapters`) is shared. A policy that cannot plan for an episode's frames
    stops it with ``stop_reason = "plan_error"`` (the record's ``extras["error"]`` says why).

    Per run: ``run_extensions()`` = ``{"fit_info": ...}`` (chosen K, criterion, per-K scores).
    Per episode: ``episode_metrics()`` = ``{"generated_path_length"}`` (seed 000 Tables 1-2; NaN on a
    plan error), ``episode_extras()`` = ``plan_points``, ``plan_time_s`` (and ``error``),
    ``episode_trace()`` = ``{"generated": (T, 3) planned positions}``; ``last_plan`` is the plan.
    """

    name: str = "policy"

    # ------------------------------------------------------------------ the LfD interface
    @abstractmethod
    def fit(self, demos: DemonstrationSet) -> Policy:
        """Learn from demonstrations; returns ``self``."""

    @abstractmethod
    def plan(self, frames: EpisodeFrames) -> Plan:
        """Generate the reference for an episode's frames."""

    @abstractmethod
    def start(self, plan: Plan) -> None:
        """Start executing ``plan`` (resets tracking state)."""

    @abstractmethod
    def command(self, observation: ImpedanceObservation) -> Command:
        """The impedance command for the current observation."""

    # ------------------------------------------------------------------ the Method interface
    def env_requirements(self) -> EnvRequirements:
        """Pose actions, default observation (:data:`~lfd_torch.policies.adapters.POSE_ACTION`)."""
        return POSE_ACTION

    def learn(
        self,
        env_factory: Callable[[], Any],
        demonstrations: DemonstrationSet | None,
        budget: Budget,
        callbacks: Sequence[RecordCallback] = (),
    ) -> list[EpisodeRecord]:
        """Fit on ``demonstrations`` (no env interaction, no training records)."""
        if demonstrations is None:
            raise ValueError(f"{self.name} learns from demonstrations, but the experiment has none")
        self.fit(demonstrations)
        return []

    def reset(self, context: EpisodeContext) -> None:
        """Plan for the env's episode frames (its start pose and goal pose) and start tracking."""
        env = context.env
        p0, q0 = env.initial_pose  # type: ignore[attr-defined]
        frames = EpisodeFrames(
            initial=Pose(torch.as_tensor(p0, dtype=torch.float64), torch.as_tensor(q0, dtype=torch.float64)),
            goal=Pose(
                torch.as_tensor(env.goal_pos, dtype=torch.float64),  # type: ignore[attr-defined]
                torch.as_tensor(env.goal_quat, dtype=torch.float64),  # type: ignore[attr-defined]
            ),
        )
        self.last_plan: Plan | None = None
        self._last_command: Command | None = None
        self._plan_error: str | None = None
        t0 = time.perf_counter()
        try:
            plan = self.plan(frames)
        except Exception as err:  # a method that cannot plan for these frames fails the episode
            self._plan_error = f"{type(err).__name__}: {err}"
            self._plan_time_s = time.perf_counter() - t0
            return
        self._plan_time_s = time.perf_counter() - t0
        self.last_plan = plan
        self.start(plan)

    def act(self, observation: Observation) -> np.ndarray:
        """``command(impedance view of observation)`` as the env's pose action."""
        if self._plan_error is not None:
            raise RuntimeError(f"{self.name} has no plan for this episode ({self._plan_error})")
        cmd, action = self._command_and_action(observation)
        self._last_command = cmd
        return action

    def _command_and_action(self, observation: Observation) -> tuple[Command, np.ndarray]:
        """:meth:`command` for an env observation (its :func:`impedance_observation`) and its action
        (:func:`command_to_action`); the tracking policies compute both from the observation's arrays
        without tensors (the same values bit for bit)."""
        cmd = self.command(impedance_observation(observation))
        return cmd, command_to_action(cmd)

    @property
    def done(self) -> bool:
        cmd = getattr(self, "_last_command", None)
        return bool(cmd is not None and cmd.done)

    @property
    def stop_reason(self) -> str | None:
        if getattr(self, "_plan_error", None) is not None:
            return "plan_error"
        cmd = getattr(self, "_last_command", None)
        return None if cmd is None or not cmd.stop_reason else str(cmd.stop_reason)

    def diagnostics(self) -> dict[str, float]:
        """The last command's ``info`` (e.g. ``band_ratio``, ``n_timeouts``)."""
        cmd = getattr(self, "_last_command", None)
        return {} if cmd is None else dict(cmd.info or {})

    def episode_metrics(self) -> dict[str, float]:
        plan = getattr(self, "last_plan", None)
        return {"generated_path_length": float("nan") if plan is None else float(plan.path_length)}

    def run_extensions(self) -> dict[str, Any]:
        """``{"fit_info": ...}`` for ``results.json``'s ``extensions["method"]``: the K of every fitted
        mixture and, for selected K, the criterion and the per-K BIC (and held-out) values."""
        info = getattr(self, "fit_info", None)
        return {"fit_info": dict(info)} if info else {}

    def episode_extras(self) -> dict[str, Any]:
        out: dict[str, Any] = {"plan_time_s": float(getattr(self, "_plan_time_s", float("nan")))}
        plan = getattr(self, "last_plan", None)
        if plan is not None:
            out["plan_points"] = int(plan.positions.shape[0])
        if getattr(self, "_plan_error", None) is not None:
            out["error"] = self._plan_error
        return out

    def episode_trace(self) -> dict[str, Any]:
        plan = getattr(self, "last_plan", None)
        return {} if plan is None else {"generated": plan.positions}
