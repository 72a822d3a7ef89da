"""Orientation policy (eq. 5-7, re-queryable online) and wrench policy with its band (eq. 8)."""

from __future__ import annotations

import math

import pytest
import torch

from lfd_torch.data import DemonstrationSet, Pose
from lfd_torch.geometry import quat_angle, quat_mul, quat_rotate, rotvec_to_quat
from lfd_torch.policies import EpisodeFrames, ImpedanceObservation, TwoPhasePolicy, wrench_band


def test_orientation_requery_reproduces_plan(two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet) -> None:
    d = pcb_demos[1]
    assert d.initial_pose is not None and d.goal_pose is not None
    plan = two_phase.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
    ex = plan.extras
    n_app = ex["cut_approach"] + 1
    q, _ = two_phase.orientation_approach.query(plan.positions[:n_app], ex["pre_assembly_pose"])
    assert float(quat_angle(q, plan.quaternions[:n_app]).max()) < 1e-9
    start = n_app + ex["n_bridge"]
    q, cov = two_phase.orientation_assembly.query(plan.positions[start:], ex["goal_pose"])
    assert float(quat_angle(q, plan.quaternions[start:]).max()) < 1e-9
    assert cov.shape == (plan.positions.shape[0] - start, 3, 3)
    # online: the policy re-queries from the measured position (here: a perturbed one)
    two_phase.orientation_mode = "online"
    try:
        two_phase.start(plan)
        p = plan.positions[0] + torch.tensor([0.0, 0.0, 0.01], dtype=torch.float64)
        cmd = two_phase.command(
            ImpedanceObservation(0.0, p, plan.quaternions[0], torch.zeros(6, dtype=torch.float64))
        )
        q_expect, _ = two_phase.orientation_approach.query(p.reshape(1, 3), ex["pre_assembly_pose"])
        assert float(quat_angle(cmd.quaternion, q_expect[0])) < 1e-9
    finally:
        two_phase.orientation_mode = "plan"


def test_orientation_frame_form_rotates_with_the_frame(two_phase: TwoPhasePolicy) -> None:
    model = two_phase.orientation_assembly
    goal = Pose(
        torch.tensor([0.48, 0.0, 0.03], dtype=torch.float64),
        torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64),
    )
    yaw = rotvec_to_quat(torch.tensor([0.0, 0.0, 0.3], dtype=torch.float64))
    goal2 = Pose(goal.position, quat_mul(yaw, goal.quaternion))
    local = torch.tensor([[0.0, 0.0, 0.01], [0.002, -0.001, 0.005]], dtype=torch.float64)
    q1, _ = model.query(goal.to_world(local), goal)
    q2, _ = model.query(goal2.to_world(local), goal2)
    # frame form: the same local query gives the same frame-relative orientation
    assert float(quat_angle(q2, quat_mul(yaw.expand(2, 4), q1)).max()) < 1e-9


def test_wrench_band_by_hand() -> None:
    cov = torch.diag(torch.tensor([4.0, 1.0, 9.0, 0.01, 0.04, 0.09], dtype=torch.float64))
    w_hat = torch.tensor([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    # without a floor the band on f_z is 5 +- beta * 3
    inside = wrench_band(
        w_hat + torch.tensor([0, 0, 5.9, 0, 0, 0.0]), w_hat, cov, beta=2.0, force_noise=0, torque_noise=0
    )
    outside = wrench_band(
        w_hat + torch.tensor([0, 0, 6.1, 0, 0, 0.0]), w_hat, cov, beta=2.0, force_noise=0, torque_noise=0
    )
    assert bool(inside.inside) and not bool(outside.inside)
    assert float(outside.max_ratio) == pytest.approx(6.1 / 6.0)
    # the noise floor widens the band: sqrt(9 + 1) * 2
    fl = wrench_band(
        w_hat + torch.tensor([0, 0, 6.1, 0, 0, 0.0]), w_hat, cov, beta=2.0, force_noise=1.0, torque_noise=0
    )
    assert float(fl.max_ratio) == pytest.approx(6.1 / (2 * math.sqrt(10.0)))
    # eigenbasis: a rotated covariance and a rotated deviation give the same ratios (force block)
    r = quat_rotate(
        rotvec_to_quat(torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)), torch.eye(3, dtype=torch.float64)
    ).T
    big = torch.block_diag(r, r)
    dev = torch.tensor([1.0, -0.5, 2.0, 0.01, 0.0, -0.02], dtype=torch.float64)
    a = wrench_band(dev, torch.zeros(6, dtype=torch.float64), cov, force_noise=0.1, torque_noise=0.01)
    b = wrench_band(
        big @ dev, torch.zeros(6, dtype=torch.float64), big @ cov @ big.T, force_noise=0.1, torque_noise=0.01
    )
    assert torch.allclose(a.ratio.sort().values, b.ratio.sort().values)
    full = wrench_band(
        dev, torch.zeros(6, dtype=torch.float64), cov, blocks="full", force_noise=0.1, torque_noise=0.01
    )
    assert torch.allclose(full.ratio.sort().values, a.ratio.sort().values)  # diagonal: the same
    with pytest.raises(ValueError, match="blocks"):
        wrench_band(dev, dev, cov, blocks="diag")
    with pytest.raises(ValueError, match="beta"):
        wrench_band(dev, dev, cov, beta=0.0)


def test_band_stops_the_motion_in_assembly(two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet) -> None:
    d = pcb_demos[0]
    assert d.initial_pose is not None and d.goal_pose is not None
    plan = two_phase.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
    i_ass = int(torch.nonzero(plan.phase == 1)[0])
    zeros = torch.zeros(6, dtype=torch.float64)
    two_phase.start(plan)
    two_phase.tracker.index = i_ass  # jump the tracker into the assembling phase
    p = plan.positions[i_ass]
    cmd = two_phase.command(ImpedanceObservation(0.0, p, plan.quaternions[i_ass], zeros))
    assert cmd.phase == "assembling" and cmd.stop_reason is None and cmd.k_pos == 3000.0
    assert cmd.info["band_active"] == 1.0 and cmd.info["band_ratio"] < 1.0
    # approaching: no band, no feed-forward even with a huge reading
    two_phase.start(plan)
    big = torch.tensor([0.0, 0.0, 80.0, 0.0, 0.0, 0.0], dtype=torch.float64)
    cmd = two_phase.command(ImpedanceObservation(0.0, plan.positions[0], plan.quaternions[0], big))
    assert cmd.stop_reason is None and cmd.phase == "approaching" and cmd.k_pos == 6000.0
    assert torch.equal(cmd.wrench_ff, zeros)
    two_phase.start(plan)
    two_phase.tracker.index = i_ass
    cmd = two_phase.command(ImpedanceObservation(0.0, p, plan.quaternions[i_ass], big))
    assert cmd.stop_reason == "wrench_band"
    # a stopped policy keeps holding where it stopped
    cmd2 = two_phase.command(ImpedanceObservation(0.1, p, plan.quaternions[i_ass], zeros))
    assert cmd2.stop_reason == "wrench_band" and torch.equal(cmd2.position, p)
    assert torch.equal(cmd2.wrench_ff, zeros)


def test_wrench_feedforward_is_the_prediction(two_phase: TwoPhasePolicy, pcb_demos: DemonstrationSet) -> None:
    d = pcb_demos[0]
    assert d.goal_pose is not None and d.initial_pose is not None
    plan = two_phase.plan(EpisodeFrames(d.initial_pose, d.goal_pose))
    last = plan.positions.shape[0] - 1
    two_phase.start(plan)
    two_phase.tracker.index = last
    w_hat = plan.extras["wrench"][last]
    cmd = two_phase.command(ImpedanceObservation(0.0, plan.positions[last], plan.quaternions[last], w_hat))
    assert torch.allclose(cmd.wrench_ff, w_hat, atol=1e-9)
    assert cmd.stop_reason is None


def test_wrench_prediction_follows_a_changed_goal() -> None:
    """The per-goal rotation is cached; a different goal -- or the same Pose edited in place -- is not
    answered from the cache."""
    from lfd_torch.policies.config import ModelSelectionConfig
    from lfd_torch.policies.wrench import WrenchModel

    gen = torch.Generator().manual_seed(0)
    x = torch.rand(3, 60, 3, generator=gen, dtype=torch.float64) * 0.02
    scale = torch.tensor([100.0, 0.0, 50.0], dtype=torch.float64)
    w = torch.cat([x * scale, x.flip(-1) * 2.0], dim=-1)  # anisotropic: a rotated goal changes it
    ident = Pose(torch.zeros(3, dtype=torch.float64), torch.tensor([1.0, 0, 0, 0], dtype=torch.float64))
    wm = WrenchModel(ModelSelectionConfig(k=3)).fit(x, w, [ident] * 3)
    goal = Pose(torch.zeros(3, dtype=torch.float64), torch.tensor([1.0, 0, 0, 0], dtype=torch.float64))
    yaw = rotvec_to_quat(torch.tensor([0.0, 0.0, 0.4], dtype=torch.float64))
    rotated = Pose(goal.position.clone(), quat_mul(yaw, goal.quaternion))
    p = torch.tensor([[0.01, 0.005, 0.01]], dtype=torch.float64)
    m0, _ = wm.predict(p, goal)
    m1, _ = wm.predict(p, rotated)
    fresh = WrenchModel(wm.selection_config)
    fresh.gmm, fresh._goal_cache = wm.gmm, None
    torch.testing.assert_close(m1, fresh.predict(p, rotated)[0])
    goal.quaternion.copy_(rotated.quaternion)  # in-place edit of the cached goal's tensors
    torch.testing.assert_close(wm.predict(p, goal)[0], m1)
    assert float((m0 - m1).abs().max()) > 1e-2
