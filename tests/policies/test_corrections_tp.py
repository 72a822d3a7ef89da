"""Seed 001's TP-GMM extension (lfd_torch.policies.corrections_tp): the target frame, the correction
component stored in it, bad inputs, and short roll-outs in the real simulation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.method import Budget, RunContext
from lfd_torch.eval.rollout import run_episode
from lfd_torch.geometry import axis_angle_to_quat, quat_mul, quat_to_matrix
from lfd_torch.mixtures import TPGMM, add_tp_correction
from lfd_torch.policies.corrections_tp import (
    CorrectionTPGMMPolicy,
    pose_to_target,
    target_frame,
    target_to_pose,
)
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.tasks.insert_rotate import InsertRotateEnv

F64 = torch.float64
EE_DOWN = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=F64)


def _target(x: float, y: float, yaw_deg: float) -> tuple[torch.Tensor, torch.Tensor]:
    """A receptacle's EE goal pose: position and quaternion (fixture yaw composed with EE_DOWN)."""
    qf = axis_angle_to_quat(
        torch.tensor([0.0, 0.0, 1.0], dtype=F64), torch.tensor(math.radians(yaw_deg), dtype=F64)
    )
    return torch.tensor([x, y, 0.138], dtype=F64), quat_mul(qf, EE_DOWN)


def _synthetic_tp() -> TPGMM:
    """A one-frame TP-GMM on [x, p_T, eta] of a straight descent with a yaw turn at the end."""
    g = torch.Generator().manual_seed(0)
    x = torch.linspace(0, 1, 200, dtype=F64)
    p = torch.stack([0.02 * (1 - x), 0 * x, -0.1 * (1 - x)], -1) + 1e-4 * torch.randn(
        200, 3, generator=g, dtype=F64
    )
    eta = torch.stack([0 * x, 0 * x, -0.26 * (1 - x)], -1) + 1e-3 * torch.randn(
        200, 3, generator=g, dtype=F64
    )
    return TPGMM(5, seed=0).fit(torch.cat([x[:, None], p, eta], -1).unsqueeze(0))


def test_pose_to_target_and_back_round_trip() -> None:
    gp, gq = _target(0.52, -0.01, 17.0)
    p = torch.tensor([[0.50, 0.02, 0.20], [0.53, -0.02, 0.15]], dtype=F64)
    q = quat_mul(
        gq,
        axis_angle_to_quat(
            torch.tensor([0.3, -0.2, 1.0], dtype=F64).expand(2, 3), torch.tensor([0.2, -0.4], dtype=F64)
        ),
    )
    pt, eta = pose_to_target(p, q, gp, gq)
    # the position is seen in the target's axes, the orientation as the half-angle log relative to it
    torch.testing.assert_close(pt, (p - gp) @ quat_to_matrix(gq))
    torch.testing.assert_close(eta.norm(dim=-1), torch.tensor([0.1, 0.2], dtype=F64))
    pw, qw = target_to_pose(pt, eta, gp, gq)
    np.testing.assert_allclose(pw, p.numpy(), atol=1e-12)
    np.testing.assert_allclose(np.abs((qw * q.numpy()).sum(-1)), 1.0, atol=1e-12)


def test_a_correction_recorded_at_one_target_maps_to_the_same_relative_pose_at_another() -> None:
    tp = _synthetic_tp()
    g1p, g1q = _target(0.50, 0.00, 0.0)
    g2p, g2q = _target(0.53, -0.02, 25.0)
    # the operator's corrected EE pose at target 1 (world), as the model's world variables [p, eta]
    pc = g1p + torch.tensor([0.004, -0.003, 0.012], dtype=F64)
    qc = quat_mul(
        g1q, axis_angle_to_quat(torch.tensor([0.0, 0.1, 1.0], dtype=F64), torch.tensor(-0.3, dtype=F64))
    )
    pt1, eta1 = pose_to_target(pc, qc, g1p, g1q)
    A1, b1 = target_frame(g1p, g1q)
    y = torch.cat([pt1 @ quat_to_matrix(g1q).T + g1p, eta1])
    new = add_tp_correction(tp, 0.8, y, A1, b1, sigma_y=torch.full((6,), 1e-6, dtype=F64), sigma_x_form="std")
    # stored in the target frame: the pose relative to the receptacle
    torch.testing.assert_close(new.means[0, -1, 1:4], pt1)
    torch.testing.assert_close(new.means[0, -1, 4:], eta1)
    # at target 2 the component is the same pose relative to the moved receptacle, by an independent
    # construction: T2 * T1^-1 * (pc, qc)
    A2, b2 = target_frame(g2p, g2q)
    mu_w = A2[0] @ new.means[0, -1] + b2[0]
    pw2, qw2 = target_to_pose(new.means[0, -1, 1:4], new.means[0, -1, 4:], g2p, g2q)
    np.testing.assert_allclose(mu_w[1:4].numpy(), pw2, atol=1e-12)  # the TP-GMM frame says the same
    R1, R2 = quat_to_matrix(g1q), quat_to_matrix(g2q)
    expect_p = (R2 @ R1.T @ (pc - g1p) + g2p).numpy()
    expect_q = quat_mul(g2q, quat_mul(torch.stack([g1q[0], -g1q[1], -g1q[2], -g1q[3]]), qc)).numpy()
    np.testing.assert_allclose(pw2, expect_p, atol=1e-12)
    np.testing.assert_allclose(abs(float(np.dot(qw2, expect_q))), 1.0, atol=1e-12)
    # and the TP-GMR at x~ for target 2 moves towards it (how far depends on eq. 6's prior and
    # eq. 8's sigma_x, not on Sigma_y: the component has Sigma_yx = 0), far from x~ it stays put
    xs = torch.tensor([0.8, 0.1], dtype=F64)
    mean, _ = new.predict(xs, A2, b2, [0], list(range(1, 7)))
    old, _ = tp.predict(xs, A2, b2, [0], list(range(1, 7)))
    d_new, d_old = (np.linalg.norm(m[0, :3].numpy() - expect_p) for m in (mean, old))
    assert d_new < 0.5 * d_old
    np.testing.assert_allclose(mean[1].numpy(), old[1].numpy(), atol=1e-6)


def test_the_added_component_follows_eq6_to_eq8_in_the_target_frame() -> None:
    tp = _synthetic_tp()
    gp, gq = _target(0.51, 0.01, -20.0)
    A, b = target_frame(gp, gq)
    y = torch.tensor([0.52, 0.0, 0.15, 0.0, 0.0, -0.1], dtype=F64)
    sy = torch.tensor([1e-6] * 3 + [1e-4] * 3, dtype=F64)
    new = add_tp_correction(tp, 0.5, y, A, b, alpha=0.5, sigma_y=sy, sigma_x_form="std")
    w = tp.weights
    torch.testing.assert_close(new.weights[-1], 0.5 * w.min() / (w.sum() + 0.5 * w.min()))
    cx = tp.means[0, :, 0]
    d = torch.minimum((cx[cx <= 0.5] - 0.5).abs().min(), (cx[cx >= 0.5] - 0.5).abs().min())
    cov = new.covariances[0, -1]
    torch.testing.assert_close(cov[0, 0], (d / 3) ** 2)
    # Sigma_y in world axes, seen from the yawed target: R^T diag R for position, unchanged for eta
    R = quat_to_matrix(gq)
    torch.testing.assert_close(cov[1:4, 1:4], R.T @ torch.diag(sy[:3]) @ R)
    torch.testing.assert_close(cov[4:, 4:], torch.diag(sy[3:]))
    assert float(cov[0, 1:].abs().max()) == 0.0


@pytest.mark.parametrize(
    ("params", "err", "match"),
    [
        ({"alpha": 0.0}, ValueError, "alpha"),
        ({"strategy": "redemonstration"}, ValueError, "strategy"),
        ({"sigma_x_form": "var"}, ValueError, "sigma_x_form"),
        ({"sigma_y": [1e-6]}, ValueError, "sigma_y"),
        ({"sigma_y": [1e-6, -1.0]}, ValueError, "sigma_y"),
        ({"impedance_phase": 2.0}, ValueError, "impedance_phase"),
        ({"rotation_scale": 0.0}, ValueError, "rotation_scale"),
        ({"operator": {"bias": 1.0}}, ValueError, "operator.bias"),
        ({"operator": {"noise": 1.0}}, TypeError, "operator option"),
        ({"alhpa": 1.0}, TypeError, "alhpa"),
    ],
)
def test_bad_options_name_the_problem(params, err, match) -> None:
    with pytest.raises(err, match=match):
        CorrectionTPGMMPolicy(**params)


def test_bad_frames_and_an_unfitted_policy_name_the_problem() -> None:
    with pytest.raises(ValueError, match="target frame"):
        target_frame([0.5, 0.0], [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="target frame"):
        target_frame([0.5, 0.0, float("nan")], [1.0, 0.0, 0.0, 0.0])
    with pytest.raises(RuntimeError, match="not fitted"):
        CorrectionTPGMMPolicy().reference(10, [0.5, 0.0, 0.1], [0.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="demonstrations"):
        CorrectionTPGMMPolicy().learn(lambda: None, None, Budget())


def test_novel_target_condition_moves_the_receptacle_within_its_limits() -> None:
    env = InsertRotateEnv(action_mode="pose")
    specs = make_episode_specs("insert_rotate_novel_target", env=env, run_seed=3, n_episodes=50)
    assert len(specs) == 50 and len({s.seed for s in specs}) == 50
    f0 = env.spec_scene.fixture_pos
    for s in specs:
        pos, yaw = s.options["goal"]
        assert max(abs(pos[0] - f0[0]), abs(pos[1] - f0[1])) <= 0.03 and pos[2] == f0[2]
        assert abs(math.degrees(yaw)) <= 30.0 and len(s.options["initial_joints"]) == 7
        assert s.description["target_yaw_deg"] == pytest.approx(math.degrees(yaw))
    for bad, match in (
        ({"n_episodes": 0}, "n_episodes"),
        ({"offset_xy": -0.01}, "offset_xy"),
        ({"yaw_deg": 95.0}, "yaw_deg"),
    ):
        with pytest.raises(ValueError, match=match):
            make_episode_specs("insert_rotate_novel_target", env=env, run_seed=0, **bad)
    env.close()


@pytest.fixture(scope="module")
def tp_demos() -> DemonstrationSet:
    return record_demonstrations("insert_rotate", 4, seed=5000, fps=50.0, progress=False)


def test_the_tp_gmm_inserts_at_novel_targets_in_simulation(tp_demos) -> None:
    pol = CorrectionTPGMMPolicy(strategy="none", ks=[4, 6, 8]).fit(tp_demos)
    env = InsertRotateEnv(action_mode="pose")
    specs = make_episode_specs("insert_rotate_novel_target", env=env, run_seed=0, n_episodes=2)
    for s in specs:
        rec = run_episode(env, pol, s, seed=0, stage="eval", settle_time=0.5).record
        assert rec.success, (s.description, rec.failure_reason)
        # the part ended in the moved receptacle: it sits at the receptacle's pose
        pos, yaw = s.options["goal"]
        np.testing.assert_allclose(env.fixture_pos, pos)
    env.close()


def test_a_correction_in_simulation_is_stored_as_the_operators_pose_in_the_target_frame(tp_demos) -> None:
    # a receptacle 1.5 mm tighter per direction than the demonstrated one: the roll-out may collide;
    # each correction's component is the operator's corrected EE pose (forward kinematics) relative
    # to the receptacle
    pol = CorrectionTPGMMPolicy(ks=[4, 6, 8], max_corrections=2, operator={"error_rate": 0.0})
    recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005, action_mode="pose"), tp_demos, Budget())
    assert 1 <= len(recs) <= 3 and all(r.stage == "train" for r in recs)
    assert [r.metrics["corrections_used"] for r in recs] == [float(i) for i in range(len(recs))]
    k = pol.bic_k
    assert pol.tp.n_components == k + len(pol.corrections) == k + len(pol.corrections_target)
    env = InsertRotateEnv(clearance=0.0005, action_mode="pose")
    env.reset(seed=0)
    for i, ev in enumerate(pol.corrections):
        mu = pol.tp.means[0, k + i]
        assert float(mu[0]) == pytest.approx(ev.x_tilde)
        p, q = pol._ee_pose_of(env, np.asarray(ev.y_tilde))
        pt, eta = pose_to_target(p, q, env.goal_pos, env.goal_quat)
        np.testing.assert_allclose(mu[1:4].numpy(), pt.numpy(), atol=1e-9)
        np.testing.assert_allclose(mu[4:].numpy(), eta.numpy(), atol=1e-9)
        # the tip of that pose is where the operator put the part (fixture frame), within the joint noise
        assert np.linalg.norm(env.ee_to_fixture(p[None], q[None])[0] - ev.tip_reached) < 3e-3
    env.close()


def test_a_force_abort_is_corrected_where_the_robot_stopped_not_at_the_plan_end() -> None:
    # 2 mm demonstrations, the 0.5 mm receptacle, an operator whose every correction is a wrong one
    # (error_rate 1), run seed 1: training episodes 2 and 3 end in excessive_force aborts in the
    # insertion, with no unexpected collision. The operator corrects the pose the robot stands in, so
    # that correction belongs at the abort's x, not at x = 1 (found in set 0 of
    # experiment=corrections_tpgmm_tight before the run seed entered the training draws, where the
    # x = 1 correction pulled the plan's end back up to the bore's entry)
    demos = record_demonstrations("insert_rotate", 5, seed=0, fps=50.0, progress=False)
    pol = CorrectionTPGMMPolicy(max_corrections=5, operator={"error_rate": 1.0})
    pol.begin_run(RunContext(output_dir=Path("."), seed=1))
    recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005, action_mode="pose"), demos, Budget())
    aborts = [i for i, r in enumerate(recs[:-1]) if r.failure_reason == "excessive_force"]
    assert aborts, f"the scenario no longer has a force abort: {[r.failure_reason for r in recs]}"
    for i in aborts:
        assert math.isnan(recs[i].metrics["collision_x"])
        x_stop = (recs[i].n_steps - 1) / (pol.n_plan - 1)
        assert x_stop < 0.9
        assert pol.corrections[i].x_tilde == pytest.approx(x_stop)


def test_the_tp_plots_draw_a_fitted_model_with_a_correction(tp_demos, tmp_path) -> None:
    # Fig. 4 / 6 / 8 of the TP variant from a real fit, a real correction (0.5 mm receptacle) and a
    # real roll-out at a moved receptacle: both files are written, the model history has the correction
    pol = CorrectionTPGMMPolicy(ks=[4, 6, 8], max_corrections=1, operator={"error_rate": 0.0})
    pol.learn(lambda: InsertRotateEnv(clearance=0.0005, action_mode="pose"), tp_demos, Budget())
    assert len(pol.corrections) == 1 and len(pol.tp_history) == 2 and pol.tp_history[-1] is pol.tp
    assert len(pol.train_ee_target) == 2 and pol.train_ee_target[0].shape[1] == 3
    env = InsertRotateEnv(clearance=0.0005, action_mode="pose")
    spec = make_episode_specs("insert_rotate_novel_target", env=env, run_seed=0, n_episodes=1)[0]
    tr = run_episode(env, pol, spec, seed=0, stage="eval", settle_time=0.5)
    env.close()
    np.testing.assert_allclose(tr.data["goal_pos"], env.goal_pos)
    paths = pol.run_plots(tmp_path, {"insert_rotate_novel_target": [tr]})
    assert [p.name for p in paths] == ["corrections_tp_target_frame.png", "corrections_tp_cartesian.png"]
    for p in paths:
        assert p.is_file() and p.stat().st_size > 20_000


def test_training_draws_belong_to_the_run(tp_demos) -> None:
    """As the joint-space policy's: training starts and the operator's draws belong to the run seed;
    the same run seed repeats the run exactly."""

    def first_run(run_seed: int):
        pol = CorrectionTPGMMPolicy(ks=[4, 6, 8], max_corrections=1)
        pol.begin_run(RunContext(output_dir=Path("."), seed=run_seed))
        recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005, action_mode="pose"), tp_demos, Budget())
        return recs[0], pol

    r0, p0 = first_run(0)
    r1, p1 = first_run(1)
    assert r0.extras["start_tip"] != r1.extras["start_tip"]
    assert p0.run_seeds.operator == (300_017, 0) and p1.run_seeds.operator == (300_017, 1)
    assert np.linalg.norm(np.subtract(p0.corrections[0].tip_reached, p1.corrections[0].tip_reached)) > 1e-5
    r1b, p1b = first_run(1)
    assert r1b.extras["start_tip"] == r1.extras["start_tip"]
    assert p1b.corrections[0].tip_reached == p1.corrections[0].tip_reached
