"""Switch strategy between the approaching and assembling policies (seed 000 sec. 2.2.1)."""

from __future__ import annotations

import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.geometry import quat_angle
from lfd_torch.policies import EpisodeFrames, TwoPhasePolicy, switch_trajectories


def test_switch_trajectories_properties() -> None:
    na, nb = 50, 40
    ta, tb = torch.linspace(0, 1, na, dtype=torch.float64), torch.linspace(0, 1, nb, dtype=torch.float64)
    app = torch.stack([ta, ta**2, torch.zeros_like(ta)], -1)
    ass = torch.stack([1.2 + tb, 1.0 + tb, torch.ones_like(tb)], -1)
    sw = switch_trajectories(app, ass, ta, tb, t_cut_approach=0.8, t_cut_assembly=0.1)
    ia, ib = sw.cut_approach, sw.cut_assembly
    assert ia == int((ta - 0.8).abs().argmin()) and ib == int((tb - 0.1).abs().argmin())
    assert sw.n_bridge == ib  # n~_ass points: the assembly keeps its point count
    assert sw.positions.shape[0] == (ia + 1) + sw.n_bridge + (nb - ib)
    # the kept parts are the untouched generated points; the removed segments are gone
    assert torch.equal(sw.positions[: ia + 1], app[: ia + 1])
    assert torch.equal(sw.positions[ia + 1 + sw.n_bridge :], ass[ib:])
    # the bridge lies on the segment between the cutting points, evenly spaced, endpoints excluded
    bridge = sw.positions[sw.source == 1]
    d = ass[ib] - app[ia]
    expected = app[ia] + sw.bridge_s[:, None] * d
    assert torch.allclose(bridge, expected)
    steps = torch.diff(torch.cat([app[ia : ia + 1], bridge, ass[ib : ib + 1]]), dim=0).norm(dim=-1)
    assert torch.allclose(steps, steps[0].expand_as(steps))
    assert sw.source.tolist() == [0] * (ia + 1) + [1] * sw.n_bridge + [2] * (nb - ib)
    # an explicit bridge length
    sw7 = switch_trajectories(app, ass, ta, tb, 0.8, 0.1, n_bridge=7)
    assert sw7.n_bridge == 7 and int((sw7.source == 1).sum()) == 7
    with pytest.raises(ValueError, match="n_bridge"):
        switch_trajectories(app, ass, ta, tb, 0.8, 0.1, n_bridge=-1)


def test_plan_switch_extras_and_continuity(two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet) -> None:
    d = pcb_demos[0]
    assert d.initial_pose is not None and d.goal_pose is not None
    plan = two_phase.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
    ex = plan.extras
    cut_a, cut_b, nb = ex["cut_approach"], ex["cut_assembly"], ex["n_bridge"]
    assert ex["t_cut_approach"] == pytest.approx(float(two_phase.approach.time_centres.max()), abs=0.6 / 99)
    assert ex["t_cut_assembly"] == pytest.approx(float(two_phase.assembly.time_centres.min()), abs=0.6 / 99)
    assert nb == cut_b
    assert plan.positions.shape[0] == cut_a + 1 + nb + (ex["assembly_raw"].shape[0] - cut_b)
    assert torch.equal(plan.positions[cut_a], ex["approach_raw"][cut_a])
    assert torch.equal(plan.positions[cut_a + 1 + nb], ex["assembly_raw"][cut_b])
    # dummy pre-assembly frame = last generated approach pose
    assert torch.equal(ex["dummy_pre_assembly_pose"].position, ex["approach_raw"][-1])
    # phases: approach + bridge approaching, the rest assembling
    assert plan.phase[: cut_a + 1 + nb].eq(0).all() and plan.phase[cut_a + 1 + nb :].eq(1).all()
    # no jump: the step across the switch is no larger than a few typical steps
    steps = plan.positions.diff(dim=0).norm(dim=-1)
    assert float(steps.max()) < 0.05
    # orientation continuous across the bridge (re-queried, blended)
    lo, hi = ex["bridge"]
    ang = quat_angle(plan.quaternions[lo - 1 : hi + 1][1:], plan.quaternions[lo - 1 : hi + 1][:-1])
    assert float(ang.max()) < 0.05
    assert torch.allclose(
        plan.quaternions.norm(dim=-1), torch.ones(plan.quaternions.shape[0], dtype=torch.float64)
    )
