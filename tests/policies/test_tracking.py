"""Point-by-point tracking (seed 000 sec. 3.2): advance on the 0.2 mm threshold or a per-point timeout."""

from __future__ import annotations

import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.policies import (
    EpisodeFrames,
    ImpedanceObservation,
    PointTracker,
    SingleTPGMMPolicy,
    TwoPhasePolicy,
)


def _line(n: int = 5, step: float = 0.001) -> torch.Tensor:
    x = torch.arange(n, dtype=torch.float64) * step
    return torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], -1)


def test_advance_on_threshold_and_skip_reached_points() -> None:
    pts = _line()
    tr = PointTracker(pts, threshold=2e-4, timeout_s=1.0)
    assert tr.update(0.0, pts[0] + torch.tensor([1.9e-4, 0, 0], dtype=torch.float64)) == 1
    assert tr.update(0.01, pts[0]) == 1  # 1 mm away from point 1: stays
    # a measurement within the threshold of points 0, 1 and 2: all reached points are passed at once
    dense = torch.cat([pts[:1], pts[:1] + 1e-5, pts[:1] + 2e-5, pts[1:]])
    tr2 = PointTracker(dense, threshold=2e-4, timeout_s=1.0)
    assert tr2.update(0.0, dense[0]) == 3
    assert not tr2.done and tr2.n_timeouts == 0


def test_timeout_advances_exactly_one_point_and_finishes() -> None:
    pts = _line(3)
    far = torch.tensor([1.0, 1.0, 1.0], dtype=torch.float64)
    tr = PointTracker(pts, threshold=2e-4, timeout_s=0.125)
    assert tr.update(0.0, far) == 0
    assert tr.update(0.0625, far) == 0
    assert tr.update(0.125, far) == 1 and tr.n_timeouts == 1
    assert tr.update(0.1875, far) == 1
    assert tr.update(0.25, far) == 2
    assert not tr.done
    assert tr.update(0.375, far) == 2 and tr.done and tr.n_timeouts == 3
    assert tr.update(5.0, pts[2]) == 2 and tr.done  # done stays done


def test_reaching_the_last_point_finishes() -> None:
    pts = _line(2)
    tr = PointTracker(pts)
    tr.update(0.0, pts[0])
    tr.update(0.01, pts[1])
    assert tr.done and tr.index == 1 and tr.n_timeouts == 0


def test_errors() -> None:
    with pytest.raises(ValueError, match="positions"):
        PointTracker(torch.zeros(3))
    with pytest.raises(ValueError, match="threshold"):
        PointTracker(_line(), threshold=0.0)


def test_policy_commands_follow_the_plan_and_gains(
    two_phase: TwoPhasePolicy, tpgmm_k8: SingleTPGMMPolicy, pcb_demos: DemonstrationSet
) -> None:
    d = pcb_demos[2]
    assert d.initial_pose is not None and d.goal_pose is not None
    zeros = torch.zeros(6, dtype=torch.float64)
    for pol, gains in (
        (two_phase, {"approaching": 6000.0, "assembling": 3000.0}),
        (tpgmm_k8, {"task": 3000.0}),
    ):
        plan = pol.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
        pol.start(plan)
        seen: dict[str, float] = {}
        n = plan.positions.shape[0]
        p, prev, w = plan.positions[0], 0, zeros
        for step in range(n + 1):  # a perfect robot: it reaches each commanded point by the next step
            # ... and measures the demonstrated wrench there (zero wrench while pressed is out of band)
            cmd = pol.command(ImpedanceObservation(0.01 * step, p, plan.quaternions[0], w))
            w = plan.extras["wrench"][cmd.waypoint]
            seen[cmd.phase] = cmd.k_pos
            assert cmd.gains is not None and cmd.gains["k_ori"] == pytest.approx(cmd.k_pos**0.5)
            assert cmd.gains["d_pos"] == 100.0 and cmd.gains["d_ori"] == pytest.approx(10.0)
            assert cmd.stop_reason is None and cmd.info["n_timeouts"] == 0.0
            assert cmd.waypoint > prev or cmd.done
            assert torch.equal(cmd.position, plan.positions[cmd.waypoint])
            assert torch.equal(cmd.quaternion, plan.quaternions[cmd.waypoint])
            prev, p = cmd.waypoint, cmd.position
            if cmd.done:
                break
        assert cmd.done and cmd.waypoint == n - 1 and seen == gains


def test_reset_required(pcb_demos: DemonstrationSet) -> None:
    pol = TwoPhasePolicy()
    with pytest.raises(RuntimeError, match="not fitted"):
        pol.plan(EpisodeFrames(pcb_demos[0].initial_pose, pcb_demos[0].goal_pose))  # type: ignore[arg-type]
    with pytest.raises(RuntimeError, match="start"):
        pol.command(ImpedanceObservation(0.0, torch.zeros(3), torch.tensor([1.0, 0, 0, 0]), torch.zeros(6)))
