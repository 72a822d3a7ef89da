r"""Pose helpers and the pre-assembly frame from the goal frame (seed 000 sec. 3.1, eq. 9).

The pre-assembly frame is a constant transformation of the goal frame. Two estimators:

* ``method="relative"`` (default): each demonstration's pre-assembly pose *relative to its own goal*,
  ``T_rel^(m) = T_goal^(m)^-1 T_pre^(m)`` (``p_rel = R_goal^T (p_pre - p_goal)``,
  ``q_rel = conj(q_goal) * q_pre``), averaged over the demos: positions arithmetically, quaternions by
  the chordal mean (eq. 9: leading eigenvector of ``sum q q^T``, sign fixed to ``w >= 0``). Right when
  the goals vary between demonstrations.
* ``method="absolute"``: the paper's formula as printed. Average the absolute poses first
  (``p_bar_pre``, ``p_bar_goal``, ``R_bar_pre``, ``R_bar_goal`` by eq. 9), then
  ``A_pre = A_goal diag(1, R_bar_goal^T) diag(1, R_bar_pre)`` and
  ``b_pre = A_goal [0; R_bar_goal^T p_bar_pre - R_bar_goal^T p_bar_goal] + b_goal``. It equals the
  relative estimate when every demo has the same goal.

Either way the result is ``(p_rel, q_rel)``; :meth:`PreAssemblyFrame.compose` applies it to a new
goal: ``p_pre = R_goal p_rel + p_goal``, ``q_pre = q_goal * q_rel`` (i.e. ``R_pre = R_goal R_rel``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from lfd_torch.data import Pose
from lfd_torch.geometry import frames_from_poses, quat_conj, quat_mean, quat_mul, quat_to_matrix

__all__ = ["PreAssemblyFrame", "pose_frames", "pose_inverse_compose", "to_f64_pose"]


def to_f64_pose(pose: Pose) -> Pose:
    """The pose in float64 (all policy computations are in float64)."""
    return Pose(pose.position.to(torch.float64), pose.quaternion.to(torch.float64))


def episode_frames(demos: Sequence[Any]) -> tuple[list[Pose], list[Pose]]:
    """The initial and goal poses of every demonstration, in float64.

    :raises ValueError: naming the first demonstration without one of them.
    """
    inits, goals = [], []
    for i, d in enumerate(demos):
        if d.goal_pose is None or d.initial_pose is None:
            raise ValueError(f"demonstration {i} lacks its initial_pose or goal_pose frame")
        goals.append(to_f64_pose(d.goal_pose))
        inits.append(to_f64_pose(d.initial_pose))
    return inits, goals


def pose_inverse_compose(a: Pose, b: Pose) -> tuple[Tensor, Tensor]:
    """``T_a^-1 T_b``: position ``R_a^T (p_b - p_a)`` (3,) and quaternion ``conj(q_a) * q_b`` (4,)."""
    a, b = to_f64_pose(a), to_f64_pose(b)
    r = quat_to_matrix(a.quaternion)
    return r.T @ (b.position - a.position), quat_mul(quat_conj(a.quaternion), b.quaternion)


def pose_frames(poses: Sequence[Pose]) -> tuple[Tensor, Tensor]:
    """TP-GMM task parameters of ``J`` poses for data ``[t, x, y, z]`` (seed 000 eq. 2).

    :return: ``A (J, 4, 4) = blockdiag(1, R_j)``, ``b (J, 4) = [0, p_j]``.
    """
    p = torch.stack([to_f64_pose(x).position for x in poses])
    q = torch.stack([to_f64_pose(x).quaternion for x in poses])
    a, b = frames_from_poses(p, q, input="time")
    return a, b


@dataclass
class PreAssemblyFrame:
    """Constant transformation from the goal frame to the pre-assembly frame (module docstring).

    :ivar position: ``(3,)`` pre-assembly origin in goal-frame coordinates ``p_rel``.
    :ivar quaternion: ``(4,)`` relative rotation ``q_rel`` (``R_pre = R_goal R_rel``), ``w >= 0``.
    :ivar method: the estimator used.
    """

    position: Tensor
    quaternion: Tensor
    method: str = "relative"

    @classmethod
    def fit(
        cls, goals: Sequence[Pose], pre_assembly: Sequence[Pose], method: str = "relative"
    ) -> PreAssemblyFrame:
        """Estimate from ``M`` demonstrated goal and pre-assembly (switch) poses.

        :param goals: the demos' goal poses.  :param pre_assembly: their pre-assembly poses.
        :param method: ``"relative"`` or ``"absolute"`` (module docstring).
        """
        if len(goals) != len(pre_assembly) or len(goals) == 0:
            raise ValueError(
                f"need as many goal as pre-assembly poses (>= 1), got {len(goals)} and {len(pre_assembly)}"
            )
        if method == "relative":
            rel = [pose_inverse_compose(g, p) for g, p in zip(goals, pre_assembly, strict=True)]
            p_rel = torch.stack([r[0] for r in rel]).mean(0)
            q_rel = quat_mean(torch.stack([r[1] for r in rel]))
        elif method == "absolute":
            gp = torch.stack([to_f64_pose(g).position for g in goals])
            pp = torch.stack([to_f64_pose(p).position for p in pre_assembly])
            q_goal = quat_mean(torch.stack([to_f64_pose(g).quaternion for g in goals]))
            q_pre = quat_mean(torch.stack([to_f64_pose(p).quaternion for p in pre_assembly]))
            r_goal = quat_to_matrix(q_goal)
            p_rel = r_goal.T @ pp.mean(0) - r_goal.T @ gp.mean(0)
            q_rel = quat_mul(quat_conj(q_goal), q_pre)
            q_rel = torch.where(q_rel[0] < 0, -q_rel, q_rel)
        else:
            raise ValueError(f"method must be 'relative' or 'absolute', got {method!r}")
        return cls(p_rel, q_rel / q_rel.norm(), method)

    def compose(self, goal: Pose) -> Pose:
        """The pre-assembly pose for a (new) goal pose: ``T_goal T_rel``."""
        g = to_f64_pose(goal)
        r = quat_to_matrix(g.quaternion)
        q = quat_mul(g.quaternion, self.quaternion)
        return Pose(r @ self.position + g.position, q / q.norm())

    def task_parameters(self, goal: Pose) -> tuple[Tensor, Tensor]:
        """``A_pre (4, 4)``, ``b_pre (4,)`` of the composed frame (seed 000 sec. 3.1)."""
        a, b = pose_frames([self.compose(goal)])
        return a[0], b[0]
