"""The one policy interface the rollout runner uses for every method.

A policy is fitted on demonstrations, makes a plan from an episode's task frames, and then acts on
observations at the controller's command rate (it owns the point-by-point tracking of its plan,
online re-queries such as orientation-from-position, and safety checks such as the wrench band):

>>> policy = TwoPhasePolicy(cfg).fit(demos)          # demos: lfd_torch.data.DemonstrationSet
>>> plan = policy.plan(EpisodeFrames(initial=Pose(...), goal=Pose(...)))
>>> policy.reset(plan)
>>> while True:
...     cmd = policy.act(observation)                 # Observation -> Command
...     if cmd.done or cmd.stop_reason: break
...     driver.set_target(cmd.position, cmd.quaternion, cmd.wrench_ff); driver.set_gains(cmd.gains)

Conventions: positions in metres, world frame; quaternions (w, x, y, z); wrenches ``[f, m]`` exerted by
the environment on the held part, world axes, part weight removed (``lfd_torch.sim.robot.wrench``),
the same convention as the recorded demonstrations and the controller's feed-forward term.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from lfd_torch.data import DemonstrationSet, Pose


@dataclass(frozen=True)
class EpisodeFrames:
    """The task frames a plan is made for: the start pose and the goal (assembled) pose."""

    initial: Pose
    goal: Pose


@dataclass
class Observation:
    """What a policy sees at a command step.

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
        :func:`lfd_torch.eval.rollout.command_to_action` raise ``ValueError``.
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


class Policy(ABC):
    """Base class of every method the experiments compare (``name`` goes into the results)."""

    name: str = "policy"

    @abstractmethod
    def fit(self, demos: DemonstrationSet) -> Policy:
        """Learn from demonstrations; returns ``self``."""

    @abstractmethod
    def plan(self, frames: EpisodeFrames) -> Plan:
        """Generate the reference for an episode's frames."""

    @abstractmethod
    def reset(self, plan: Plan) -> None:
        """Start executing ``plan`` (resets tracking state)."""

    @abstractmethod
    def act(self, observation: Observation) -> Command:
        """The command for the current observation."""
