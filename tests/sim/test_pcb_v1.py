"""PCB task v1 (``lfd_torch/PCBInsertion-v1``): frozen parameters, the fixture's margins and lead-ins, the
assembly-zone speed limit, the exact clearance measurement and the teacher's margins / discards."""

from __future__ import annotations

import logging
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from scipy.optimize import minimize

import lfd_torch.sim  # noqa: F401 - registers the ids
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.task_versions import DEMONSTRATION_SEEDS, pcb_fingerprint
from lfd_torch.sim.tasks import PCBInsertionEnv
from lfd_torch.sim.tasks.clearance import Boxes, box_box_distance, box_capsule_distance

ROOT = Path(__file__).resolve().parents[2]

#: v1's parameters, frozen (lfd_torch.sim.task_versions.pcb_parameters("v1")); a change here is a v2
V1_FINGERPRINT = "b0ec5a0a12763851a550bb1b3f2d1ed525df1d2dcf58fc95878b1902d138b2fd"


def _act(env, pf, phase=1.0, ff=None):
    p, q = env.fixture_to_ee_pose(np.asarray(pf, float))
    return np.concatenate([p, q, np.zeros(6) if ff is None else ff, [phase]])


def test_v1_parameters_are_frozen():
    assert pcb_fingerprint("v1") == V1_FINGERPRINT


def test_v1_experiment_configs_select_the_frozen_task():
    env = yaml.safe_load((ROOT / "conf/env/pcb_insertion_v1.yaml").read_text())
    assert env["env_id"] == "lfd_torch/PCBInsertion-v1"
    assert env["task_kwargs"] == {"version": "v1", "clearance": 0.0005}
    assert (env["policy_rate"], env["max_episode_time"], env["force_limit"], env["settle_time"]) == (
        100.0,
        30.0,
        60.0,
        0.5,
    )
    ds = yaml.safe_load((ROOT / "conf/dataset/pcb_demonstrator.yaml").read_text())
    assert (ds["seed_stride"], ds["n_demos"], ds["fps"]) == (
        DEMONSTRATION_SEEDS["seed_stride"],
        DEMONSTRATION_SEEDS["n_demos"],
        DEMONSTRATION_SEEDS["fps"],
    )


def test_v1_is_registered_and_v0_keeps_its_task():
    v1 = gym.make("lfd_torch/PCBInsertion-v1").unwrapped
    v0 = gym.make("lfd_torch/PCBInsertion-v0").unwrapped
    assert (v1.version, v1.assembly_speed_limit, v1.approach_clearance) == ("v1", 0.008, 0.0005)
    assert (v0.version, v0.assembly_speed_limit, v0.approach_clearance) == ("v0", None, None)
    assert v0.spec_scene.params["slide_height"] == pytest.approx(0.003275)
    assert v1.pcb.clearance == v0.pcb.clearance == 0.0005
    with pytest.raises(ValueError, match="version must be one of"):
        PCBInsertionEnv(version="v9")


def test_v1_nominal_path_clears_what_it_does_not_touch_by_half_a_millimetre():
    """The slide: >= 0.5 mm above the pin tops and below the lip; the walls are 0.25 mm per side (the
    board is guided there on purpose)."""
    env = PCBInsertionEnv(version="v1")
    env.reset(seed=0)
    zs = env.spec_scene.params["slide_height"]
    for x in np.linspace(-0.012, -0.0012, 12):
        c = env.feature_clearances(pose=env.fixture_to_ee_pose(np.array([x, 0.0, zs])))
        assert c["pins"] >= 0.0005 - 1e-9, (x, c)
        assert c["lip"] >= 0.0005 - 1e-9, (x, c)
        assert c["walls"] == pytest.approx(0.00025, abs=1e-9)
    # v0's slide runs 0.275 mm over the pin tops and 0.225 mm under the lip
    env0 = PCBInsertionEnv()
    env0.reset(seed=0)
    c0 = env0.feature_clearances(pose=env0.fixture_to_ee_pose(np.array([-0.005, 0.0, 0.003275])))
    assert c0["pins"] == pytest.approx(0.000275, abs=1e-9) and c0["lip"] == pytest.approx(0.000225, abs=1e-9)


@pytest.mark.parametrize(("version", "seated"), [("v0", False), ("v1", True)])
def test_pin_noses_guide_a_drop_beside_the_pins(version, seated):
    """Dropped 0.8 mm short of the pins (3x the notch clearance per side), the v1 board is guided onto
    them by the bullet noses and seated; v0's square pin tops hold it up."""
    env = PCBInsertionEnv(version=version, robot="floating")
    env.reset(seed=0)
    zs = env.spec_scene.params["slide_height"]
    env.reset(seed=0, options={"initial_pose": env.fixture_to_ee_pose(np.array([-0.0008, 0.0, zs]))})
    info = {}
    for _ in range(300):
        _, _, term, trunc, info = env.step(
            _act(env, [-0.0008, 0.0, -0.0015], ff=np.array([0, 0, 6.0, 0, 0, 0]))
        )
        if term or trunc:
            break
    assert info["success"] is seated
    if not seated:
        assert info["insertion_depth"] == pytest.approx(env.pcb.wall_height - env.pcb.pin_height, abs=1e-4)


def test_assembly_zone_speed_limit_caps_the_commanded_target():
    env = PCBInsertionEnv(version="v1", policy_rate=100.0)
    env.reset(seed=0)
    start = env.fixture_to_ee_pose(np.array([-0.012, 0.0, 0.016]))
    env.reset(seed=0, options={"initial_pose": start})
    targets = [env._target_pos.copy()]
    for _ in range(140):  # a 10 mm jump down into the case: the target moves 8 mm/s * 10 ms per step
        env.step(_act(env, [-0.012, 0.0, 0.006]))
        targets.append(env._target_pos.copy())
    steps = np.linalg.norm(np.diff(np.array(targets), axis=0), axis=1)
    assert steps.max() == pytest.approx(0.008 * env.dt, rel=1e-9)
    assert steps[:120].min() == pytest.approx(0.008 * env.dt, rel=1e-9)  # at the limit until it arrives
    assert env.part_in_fixture()[2] == pytest.approx(0.006, abs=3e-4)
    # delta actions are capped the same way
    envd = PCBInsertionEnv(version="v1", action_mode="delta")
    envd.reset(seed=0, options={"initial_pose": start})
    before = envd._target_pos.copy()
    envd.step(np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]))
    assert np.linalg.norm(envd._target_pos - before) == pytest.approx(0.008 * envd.dt, rel=1e-9)


def test_speed_limit_leaves_the_approach_free_and_v0_unlimited():
    far = np.array([-0.12, 0.05, 0.15])  # fixture frame, far above and beside the case
    for version, limited in (("v1", False), ("v0", False)):
        env = PCBInsertionEnv(version=version)
        env.reset(seed=0)
        env.reset(seed=0, options={"initial_pose": env.fixture_to_ee_pose(far)})
        before = env._target_pos.copy()
        env.step(_act(env, far + np.array([0.0, 0.0, -0.02]), phase=0.0))
        assert np.linalg.norm(env._target_pos - before) == pytest.approx(0.02, rel=1e-9), (version, limited)
    env0 = PCBInsertionEnv()
    env0.reset(seed=0)
    env0.reset(seed=0, options={"initial_pose": env0.fixture_to_ee_pose(np.array([-0.012, 0.0, 0.016]))})
    before = env0._target_pos.copy()
    env0.step(_act(env0, [-0.012, 0.0, 0.006]))
    assert np.linalg.norm(env0._target_pos - before) == pytest.approx(0.01, rel=1e-6)


def _qp_distance(a: Boxes, b: Boxes) -> float:
    """Reference: min |x - y| with x in box a[0], y in box b[0] (box coordinates u, v in [-1, 1]^3)."""

    def pts(z):
        x = a.c[0] + a.r[0] @ (a.h[0] * z[:3])
        y = b.c[0] + b.r[0] @ (b.h[0] * z[3:])
        return x, y

    def f(z):
        x, y = pts(z)
        return float(((x - y) ** 2).sum())

    best = np.inf
    rng = np.random.default_rng(0)
    for _ in range(6):
        res = minimize(
            f,
            rng.uniform(-1, 1, 6),
            bounds=[(-1, 1)] * 6,
            method="L-BFGS-B",
            options={"ftol": 1e-20, "gtol": 1e-14},
        )
        best = min(best, res.fun)
    return float(np.sqrt(max(best, 0.0)))


def _random_box(rng, centre_scale=0.02):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return Boxes(rng.normal(size=(1, 3)) * centre_scale, r[None], rng.uniform(0.001, 0.01, size=(1, 3)))


def test_box_distances_match_a_qp_reference():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        a, b = _random_box(rng), _random_box(rng)
        d = float(box_box_distance(a, b)[0])
        if d <= 0:
            continue
        assert d == pytest.approx(_qp_distance(a, b), abs=2e-7)
        checked += 1
    assert checked >= 10


def test_box_capsule_distance_of_a_pin_under_a_plate():
    plate = Boxes(np.array([[0.0, 0.0, 0.0035 + 0.0008]]), np.eye(3)[None], np.array([[0.01, 0.01, 0.0008]]))
    r = 0.00125
    d = box_capsule_distance(
        plate, np.array([[0.0, 0.0, -0.002]]), np.array([[0.0, 0.0, 0.003 - r]]), np.array([r])
    )
    assert d[0] == pytest.approx(0.0005, abs=1e-12)  # the nose top 0.5 mm under the plate
    d = box_capsule_distance(plate, np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.004]]), np.array([r]))
    assert d[0] == pytest.approx(-r)  # the segment enters the plate


def test_feature_clearances_leave_the_simulation_untouched():
    env = PCBInsertionEnv(version="v1")
    env.reset(seed=0)
    snap = env.snapshot()
    env.feature_clearances()
    env.feature_clearances(pose=env.fixture_to_ee_pose(np.zeros(3)))
    np.testing.assert_array_equal(env.snapshot()["_state"], snap["_state"])
    with pytest.raises(ValueError, match="unknown feature group"):
        env.feature_clearances(("pegs",))


def test_teacher_reports_clearances_and_redoes_a_close_approach(caplog):
    """The v1 teacher's approach keeps >= 0.5 mm from everything (seed 2: 9.8 mm from a wall's lead-in,
    the closest of seeds 0-2; farther than the 10 mm measuring range reads 10 mm); with the limit raised
    just above seed 2's clearance it is discarded, counted, and the next passing seed recorded instead."""
    caplog.set_level(logging.ERROR)
    rep: dict = {}
    demos = record_demonstrations(
        "pcb_insertion", 1, seed=2, progress=False, task_kwargs={"version": "v1"}, report=rep
    )
    assert rep["seeds"] == [2] and rep["discarded"] == [] and demos[0].success
    assert rep["approach_clearance"] == 0.0005
    approach = rep["clearances"][0]["approach"]
    assert set(approach) == {"pins", "walls", "lip", "seat", "obstacles"}
    assert set(rep["clearances"][0]["assembly"]) == {"pins", "lip", "obstacles"}
    closest = min(approach.values())
    assert 0.0005 <= closest < 0.01
    rep2: dict = {}
    record_demonstrations(
        "pcb_insertion",
        1,
        seed=2,
        progress=False,
        task_kwargs={"version": "v1"},
        report=rep2,
        approach_clearance=closest + 1e-6,
    )
    assert rep2["discarded"][0]["seed"] == 2
    assert rep2["discarded"][0]["clearance"] == pytest.approx(closest, abs=1e-12)
    assert rep2["seeds"][0] == 2 + len(rep2["discarded"])
    with pytest.raises(ValueError, match="does not measure clearances"):
        record_demonstrations("pcb_insertion", 1, progress=False, approach_clearance=0.001)
