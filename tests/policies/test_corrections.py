"""Seed 001's correction-augmented GMM policy, its teacher and its simulated operator (real MuJoCo).

The demonstrations are recorded once per session by the joint-space teacher, written as a LeRobot
dataset and read back (the policy sees what went through disk, as in the experiments).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.method import Budget, RunContext
from lfd_torch.policies.corrections import CorrectionGMMPolicy, Operator, OperatorConfig
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.insert_rotate_teacher import FIXED_JOINT, TeacherStyle, nominal_reference
from lfd_torch.sim.tasks.insert_rotate import InsertRotateEnv


@pytest.fixture(scope="session")
def ir_recorded() -> DemonstrationSet:
    return record_demonstrations("insert_rotate", 4, seed=5000, fps=50.0, progress=False)


@pytest.fixture(scope="session")
def ir_demos(ir_recorded: DemonstrationSet, tmp_path_factory: pytest.TempPathFactory) -> DemonstrationSet:
    root = tmp_path_factory.mktemp("insert_rotate") / "dataset"
    ir_recorded.to_lerobot(root, repo_id="local/insert_rotate")
    return DemonstrationSet.from_lerobot(root)


def _tips(demo, env: InsertRotateEnv) -> np.ndarray:
    return env.ee_to_fixture(demo.ee_position.numpy(), demo.ee_quaternion.numpy())


def test_demonstrations_round_trip_through_lerobot(ir_recorded, ir_demos) -> None:
    assert len(ir_demos) == len(ir_recorded) == 4
    assert ir_demos.fps == 50
    for a, b in zip(ir_recorded, ir_demos, strict=True):
        assert a.success and b.success
        torch.testing.assert_close(b.joint_positions.double(), a.joint_positions.double(), atol=1e-6, rtol=0)
        assert b.phase_names == ("approach", "insertion", "rotation")


def test_the_teacher_holds_joint_3_within_each_demonstration(ir_demos) -> None:
    q3 = [d.joint_positions[:, FIXED_JOINT].double() for d in ir_demos]
    # held within a demonstration (tracking error of the joint impedance only) ...
    assert max(float(q.std()) for q in q3) < 2e-3
    # ... at a different angle in each (the teacher *tries* to fix it, sec. III-B)
    means = torch.stack([q.mean() for q in q3])
    assert float(means.max() - means.min()) > 0.02
    assert float(means.abs().max()) <= TeacherStyle().joint3_scatter + 0.01


def test_demonstrations_overshoot_and_hesitate_near_the_fit(ir_demos) -> None:
    env = InsertRotateEnv()
    env.reset(seed=0)
    b = env.bayonet
    for d in ir_demos:
        tip = _tips(d, env)
        t = d.timestamps.numpy()
        # overshoot: above the receptacle, the tip passes the slot axis by > 2 mm and comes back
        above = tip[:, 2] > b.z_top
        entry = above & (tip[:, 2] < b.z_top + 0.01)
        assert entry.any()
        assert tip[entry, 0].max() > 0.002
        # hesitation: during the approach the speed drops below 10 % of its peak for >= 0.15 s
        v = np.linalg.norm(np.diff(tip, axis=0), axis=1) / np.diff(t)
        app = (d.phase.numpy()[1:] == 0) & (t[1:] > 0.3)
        slow = (v < 0.1 * v.max()) & app
        run = best = 0
        for s in slow:
            run = run + 1 if s else 0
            best = max(best, run)
        assert best * (t[1] - t[0]) >= 0.15
    env.close()


def test_fit_selects_k_by_bic_and_gmr_follows_the_aligned_demonstrations(ir_demos) -> None:
    pol = CorrectionGMMPolicy(ks=[1, 2, 4, 6, 8])
    pol.fit(ir_demos)
    assert pol.bic_k in (1, 2, 4, 6, 8)
    assert pol.gmm.n_components == pol.bic_k
    ref = pol.reference(50)
    assert ref.shape == (50, 7)
    q0 = torch.stack([d.joint_positions[0] for d in ir_demos]).double().mean(0).numpy()
    assert np.abs(ref[0] - q0).max() < 0.05
    # the GMR follows the mean of the aligned demonstrations (x on the model's N points)
    full = pol.reference(pol.cfg.n_points)
    mean = pol.data_x[..., 1:].mean(0)
    assert np.abs(full - mean).mean() < 0.01


def test_learn_corrects_at_each_collision_until_an_episode_is_collision_free(ir_demos) -> None:
    # the receptacle made 0.5 mm tighter per direction than the demonstrated one: the first GMR
    # roll-out collides for sure; the loop corrects until a collision-free episode or the budget
    seen = []
    pol = CorrectionGMMPolicy(ks=[4, 6, 8], max_corrections=2, operator={"error_rate": 0.0})
    recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005), ir_demos, Budget(), callbacks=[seen.append])
    assert seen == recs and 1 <= len(recs) <= 3
    assert all(r.stage == "train" for r in recs)
    assert [r.episode for r in recs] == list(range(len(recs)))
    assert recs[0].failure_reason == "unexpected_collision"
    assert 0.0 < recs[0].metrics["collision_x"] <= 1.0
    assert [r.metrics["corrections_used"] for r in recs] == [float(i) for i in range(len(recs))]
    # one Gaussian per correction (eq. 6-8), centred at (x~, y~)
    k = pol.bic_k
    assert pol.gmm.n_components == k + len(pol.corrections)
    assert len(pol.corrections) == len(recs) - 1 or recs[-1].failure_reason == "unexpected_collision"
    for i, ev in enumerate(pol.corrections):
        mu = pol.gmm.means[k + i].detach().numpy()
        assert mu[0] == pytest.approx(ev.x_tilde)
        np.testing.assert_allclose(mu[1:], ev.y_tilde, atol=1e-12)
        assert ev.x_tilde == pytest.approx(recs[i].metrics["collision_x"]) or math.isnan(
            recs[i].metrics["collision_x"]
        )
    # the loop ends at a collision-free episode or when the budget is spent
    last = recs[-1]
    assert last.failure_reason != "unexpected_collision" or len(recs) == 3
    for r in recs[:-1]:
        assert r.failure_reason in ("unexpected_collision", "not_seated")


def test_the_no_correction_baseline_rolls_out_once(ir_demos) -> None:
    pol = CorrectionGMMPolicy(strategy="none", ks=[4, 6])
    recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005), ir_demos, Budget())
    assert len(recs) == 1 and recs[0].metrics["corrections_used"] == 0.0
    assert pol.name == "no_correction" and pol.corrections == []


def test_the_operator_moves_the_part_towards_the_nearest_reference_pose() -> None:
    env = InsertRotateEnv()
    env.reset(seed=0)
    ref = nominal_reference(env)
    i = int(np.argmax(ref["phase"] >= 1)) + 5  # a pose in the slot
    q = ref["joints"][i].copy()
    q[0] += 0.01  # ~5 mm beside it
    env.reset(seed=0, options={"initial_joints": q})
    p_c = env.part_in_fixture().copy()
    exact = Operator(
        env,
        OperatorConfig(bias=0.0, noise_position=0.0, noise_yaw_deg=0.0, noise_joint=0.0, error_rate=0.0),
        0,
        0.0,
    )
    y, ev = exact.correct(0.5, 0)
    assert np.linalg.norm(np.asarray(ev.tip_reached) - ev.tip_ideal) < 1e-9
    assert np.linalg.norm(np.asarray(ev.tip_ideal) - p_c) < np.linalg.norm(p_c - ref["tip"][0])
    assert y.shape == (7,) and y[FIXED_JOINT] == pytest.approx(q[FIXED_JOINT])
    env.reset(seed=0, options={"initial_joints": q})
    half = Operator(
        env,
        OperatorConfig(bias=0.5, noise_position=0.0, noise_yaw_deg=0.0, noise_joint=0.0, error_rate=0.0),
        0,
        0.0,
    )
    _, ev2 = half.correct(0.5, 0)
    np.testing.assert_allclose(ev2.tip_reached, 0.5 * (np.asarray(ev2.tip_ideal) + p_c), atol=1e-9)
    env.reset(seed=0, options={"initial_joints": q})
    wrong = Operator(
        env,
        OperatorConfig(bias=0.0, noise_position=0.0, noise_yaw_deg=0.0, noise_joint=0.0, error_rate=1.0),
        0,
        0.0,
    )
    _, ev3 = wrong.correct(0.5, 0)
    assert ev3.wrong
    assert np.linalg.norm(np.asarray(ev3.tip_reached) - ev3.tip_ideal) == pytest.approx(0.005)
    env.close()


@pytest.mark.parametrize(
    ("params", "err", "match"),
    [
        ({"alpha": 0.0}, ValueError, "alpha"),
        ({"strategy": "retry"}, ValueError, "strategy"),
        ({"sigma_x_form": "var"}, ValueError, "sigma_x_form"),
        ({"sigma_y": -1.0}, ValueError, "sigma_y"),
        ({"operator": {"bias": 1.0}}, ValueError, "operator.bias"),
        ({"operator": {"noise": 1.0}}, TypeError, "operator option"),
        ({"alhpa": 1.0}, TypeError, "alhpa"),
    ],
)
def test_bad_options_name_the_problem(params, err, match) -> None:
    with pytest.raises(err, match=match):
        CorrectionGMMPolicy(**params)


def test_training_draws_belong_to_the_run(ir_demos) -> None:
    """Training starts, the operator's draws and re-demonstrations are seeded with the run seed (the
    demonstration set): before, every set drew the same ones (the first correction was wrong in every
    set); the same run seed repeats the run exactly."""

    def first_run(run_seed: int):
        pol = CorrectionGMMPolicy(ks=[4, 6, 8], max_corrections=1)
        pol.begin_run(RunContext(output_dir=Path("."), seed=run_seed))
        recs = pol.learn(lambda: InsertRotateEnv(clearance=0.0005), ir_demos, Budget())
        return recs[0], pol

    r0, p0 = first_run(0)
    r1, p1 = first_run(1)
    assert r0.extras["start_tip"] != r1.extras["start_tip"]
    assert p0.run_seeds.operator == (300_017, 0) and p1.run_seeds.operator == (300_017, 1)
    assert p0.run_seeds.redemo(2) != p1.run_seeds.redemo(2)
    assert np.linalg.norm(np.subtract(p0.corrections[0].y_tilde, p1.corrections[0].y_tilde)) > 1e-6
    r1b, p1b = first_run(1)
    assert r1b.extras["start_tip"] == r1.extras["start_tip"]
    assert p1b.corrections[0].y_tilde == p1.corrections[0].y_tilde


def test_run_seeds_keep_training_starts_apart_from_the_evaluation_starts() -> None:
    from lfd_torch.policies.corrections import RunSeeds

    train = {RunSeeds.of(300_000, 700_000, s).train_starts + i for s in range(20) for i in range(9)}
    evaluation = {
        100_000 + 10_000 * s + off + i for s in range(20) for off in (60_000, 80_000) for i in range(50)
    }
    assert not train & evaluation
    redemos = [RunSeeds.of(300_000, 700_000, s).redemo(i) for s in range(20) for i in range(9)]
    assert len(set(redemos)) == len(redemos)
    with pytest.raises(ValueError, match="run seed"):
        RunSeeds.of(300_000, 700_000, 1000)
