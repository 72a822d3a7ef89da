"""Pre-assembly frame from the goal frame (seed 000 eq. 9 and the A_pre / b_pre formula)."""

from __future__ import annotations

import math

import pytest
import torch

from lfd_torch.data import Pose
from lfd_torch.geometry import quat_angle, quat_mul, quat_to_matrix, rotvec_to_quat
from lfd_torch.policies import PreAssemblyFrame


def _pose(p: list[float], rotvec: list[float]) -> Pose:
    return Pose(
        torch.tensor(p, dtype=torch.float64), rotvec_to_quat(torch.tensor(rotvec, dtype=torch.float64))
    )


def _hand_eq9(qs: torch.Tensor) -> torch.Tensor:
    """Leading eigenvector of Q = sum q q^T (eq. 9), sign w >= 0."""
    vals, vecs = torch.linalg.eigh(qs.T @ qs)
    v = vecs[:, -1]
    return v if v[0] >= 0 else -v


def test_fixed_goal_matches_paper_formula_by_hand() -> None:
    goal = _pose([0.5, 0.1, 0.02], [0.0, math.pi, 0.0])
    pres = [
        _pose([0.48, 0.1, 0.06], [0.02, math.pi - 0.01, 0.0]),
        _pose([0.481, 0.099, 0.061], [-0.01, math.pi + 0.02, 0.01]),
        _pose([0.479, 0.101, 0.059], [0.0, math.pi, -0.02]),
    ]
    rel = PreAssemblyFrame.fit([goal] * 3, pres, "relative")
    ab = PreAssemblyFrame.fit([goal] * 3, pres, "absolute")
    # hand computation of the paper's formula: p_bar, R_bar by eq. 9
    p_bar_pre = torch.stack([p.position for p in pres]).mean(0)
    q_bar_pre = _hand_eq9(torch.stack([p.quaternion for p in pres]))
    r_goal = quat_to_matrix(goal.quaternion)
    r_pre = quat_to_matrix(q_bar_pre)
    new_goal = _pose([0.3, -0.2, 0.05], [0.0, math.pi, 0.4])
    a_goal = torch.eye(4, dtype=torch.float64)
    a_goal[1:, 1:] = quat_to_matrix(new_goal.quaternion)
    b_goal = torch.cat([torch.zeros(1, dtype=torch.float64), new_goal.position])
    m1 = torch.eye(4, dtype=torch.float64)
    m1[1:, 1:] = r_goal.T
    m2 = torch.eye(4, dtype=torch.float64)
    m2[1:, 1:] = r_pre
    a_pre = a_goal @ m1 @ m2
    b_pre = (
        a_goal
        @ torch.cat([torch.zeros(1, dtype=torch.float64), r_goal.T @ p_bar_pre - r_goal.T @ goal.position])
        + b_goal
    )
    for est in (rel, ab):
        a, b = est.task_parameters(new_goal)
        assert torch.allclose(a, a_pre, atol=1e-9)
        assert torch.allclose(b, b_pre, atol=1e-12)
    # composing with the demonstrated goal gives the average pre-assembly pose
    back = rel.compose(goal)
    assert torch.allclose(back.position, p_bar_pre, atol=1e-12)
    assert float(quat_angle(back.quaternion, q_bar_pre)) < 1e-9


def test_varying_goals_relative_estimate_is_exact_and_sign_free() -> None:
    offset_p = torch.tensor([-0.012, 0.0, 0.03], dtype=torch.float64)
    offset_q = rotvec_to_quat(torch.tensor([0.05, -0.02, 0.1], dtype=torch.float64))
    goals, pres = [], []
    for i in range(5):
        g = _pose([0.5 + 0.01 * i, -0.02 * i, 0.02], [0.0, math.pi, 0.0])
        g = Pose(
            g.position,
            quat_mul(rotvec_to_quat(torch.tensor([0, 0, 0.1 * i], dtype=torch.float64)), g.quaternion),
        )
        q = quat_mul(g.quaternion, offset_q)
        pres.append(Pose(quat_to_matrix(g.quaternion) @ offset_p + g.position, -q if i % 2 else q))
        goals.append(g)
    est = PreAssemblyFrame.fit(goals, pres)
    assert torch.allclose(est.position, offset_p, atol=1e-12)
    assert float(quat_angle(est.quaternion, offset_q)) < 1e-7
    assert est.quaternion[0] >= 0
    # the paper's absolute averaging is biased when goals rotate between demos
    ab = PreAssemblyFrame.fit(goals, pres, "absolute")
    assert float((ab.position - offset_p).norm()) > 1e-4


def test_errors() -> None:
    g = _pose([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="as many"):
        PreAssemblyFrame.fit([g], [])
    with pytest.raises(ValueError, match="method"):
        PreAssemblyFrame.fit([g], [g], "median")
