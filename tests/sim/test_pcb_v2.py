"""PCB task v2 (``lfd_torch/PCBInsertion-v2``): frozen parameters (v1's, plus the teacher's hold at the
seat and its robot-link clearance check), the link-to-obstacle clearances (exact capsules, certified
cylinders) and the v2 teacher's hold / discards."""

from __future__ import annotations

import logging
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import yaml
from scipy.optimize import minimize

import lfd_torch.sim  # noqa: F401 - registers the ids
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.task_versions import pcb_fingerprint, pcb_parameters
from lfd_torch.sim.tasks import PCBInsertionEnv
from lfd_torch.sim.tasks.clearance import Boxes, box_cylinder_distance

ROOT = Path(__file__).resolve().parents[2]

#: v2's parameters, frozen (lfd_torch.sim.task_versions.pcb_parameters("v2")); a change here is a v3
V2_FINGERPRINT = "4e08f6339f459ee359bfc8625942d44b92ddd4a015fc63aafecc01a0a2de8f82"


def test_v2_parameters_are_frozen():
    assert pcb_fingerprint("v2") == V2_FINGERPRINT


def test_v2_is_v1_plus_the_teachers_hold_and_link_clearance():
    """Geometry, contact parameters, speed limit, teacher draws and demonstration seeds are v1's."""
    v1, v2 = pcb_parameters("v1"), pcb_parameters("v2")
    assert set(v2) - set(v1) == {"robot_clearance", "teacher_seat_hold"}
    assert (v2["robot_clearance"], v2["teacher_seat_hold"]) == (0.0005, 0.5)
    for key in v1:
        if key != "version":
            assert v2[key] == v1[key], key


def test_v2_experiment_configs_select_the_frozen_task():
    env = yaml.safe_load((ROOT / "conf/env/pcb_insertion_v2.yaml").read_text())
    env1 = yaml.safe_load((ROOT / "conf/env/pcb_insertion_v1.yaml").read_text())
    assert env["env_id"] == "lfd_torch/PCBInsertion-v2"
    assert env["task_kwargs"] == {"version": "v2", "clearance": 0.0005}
    assert {k: v for k, v in env.items() if k not in ("env_id", "task_kwargs")} == {
        k: v for k, v in env1.items() if k not in ("env_id", "task_kwargs")
    }


def test_v2_is_registered():
    v2 = gym.make("lfd_torch/PCBInsertion-v2").unwrapped
    assert (v2.version, v2.assembly_speed_limit, v2.approach_clearance) == ("v2", 0.008, 0.0005)
    assert (v2.robot_clearance, v2.teacher_seat_hold) == (0.0005, 0.5)
    v1 = gym.make("lfd_torch/PCBInsertion-v1").unwrapped
    assert (v1.robot_clearance, v1.teacher_seat_hold) == (None, None)


def test_box_cylinder_distance_matches_a_reference():
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(30):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, q)
        box = Boxes(rng.normal(size=(1, 3)) * 0.02, r.reshape(1, 3, 3), rng.uniform(0.001, 0.01, size=(1, 3)))
        c, ax = rng.normal(size=(1, 3)) * 0.02, rng.normal(size=(1, 3))
        ax /= np.linalg.norm(ax)
        rad, half = rng.uniform(0.002, 0.01, 1), rng.uniform(0.002, 0.01, 1)
        d = float(box_cylinder_distance(box, c, ax, rad, half)[0])
        e1 = np.cross(ax[0], [1.0, 0, 0] if abs(ax[0, 0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(ax[0], e1)

        def f(z, box=box, c=c, ax=ax, half=half, rad=rad, e1=e1, e2=e2):
            x = box.c[0] + box.r[0] @ (box.h[0] * z[:3])
            y = c[0] + ax[0] * half[0] * z[5] + rad[0] * z[3] * (np.cos(z[4]) * e1 + np.sin(z[4]) * e2)
            return float(((x - y) ** 2).sum())

        best = min(
            minimize(
                f,
                np.r_[rng.uniform(-1, 1, 3), rng.uniform(0, 1), rng.uniform(0, 6.3), rng.uniform(-1, 1)],
                bounds=[(-1, 1)] * 3 + [(0, 1), (None, None), (-1, 1)],
                method="L-BFGS-B",
                options={"ftol": 1e-20, "gtol": 1e-14},
            ).fun
            for _ in range(10)
        )
        ref = float(np.sqrt(max(best, 0.0)))
        if ref > 1e-6:
            assert ref - 1e-6 <= d <= ref + 1e-9  # a lower bound, within 1 um of the distance
            checked += 1
        else:
            assert d == 0.0
    assert checked >= 20


def _camera_beside_link7(env: PCBInsertionEnv, gap: float) -> None:
    """Move the camera holder so the camera's -x face lies ``gap`` from link 7's cylinder (vertical at
    the start pose), at the cylinder's mid height."""
    m, d = env.model, env.data
    mujoco.mj_forward(m, d)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "panda_link7_col0")
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_camera")
    holder = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "camera_holder")
    assert abs(d.geom_xmat[g].reshape(3, 3)[2, 2]) > 1 - 1e-6  # the cylinder's axis is vertical
    want = d.geom_xpos[g] + np.array([m.geom_size[g, 0] + gap + m.geom_size[cam, 0], 0.0, 0.0])
    m.body_pos[holder] += want - d.geom_xpos[cam]
    mujoco.mj_forward(m, d)


def test_robot_clearances_measure_a_link_beside_the_camera_and_see_a_contact():
    env = PCBInsertionEnv(version="v2")
    env.reset(seed=0)
    p, q = env.fixture_to_ee_pose(np.array([-0.05, 0.0, 0.12]))
    env.reset(seed=0, options={"initial_pose": (p, q)})
    snap = env.snapshot()
    _camera_beside_link7(env, 0.002)
    r = env.robot_clearances()
    assert r["clearance"] == pytest.approx(0.002, abs=1e-6)
    assert (r["link"], r["obstacle"]) == ("panda_link7_col0", "obstacle_camera")
    np.testing.assert_array_equal(env.snapshot()["_state"], snap["_state"])  # state untouched
    _camera_beside_link7(env, -0.001)  # 1 mm into the link: MuJoCo reports the contact, we read 0
    names = {
        frozenset(
            (
                mujoco.mj_id2name(env.model, mujoco.mjtObj.mjOBJ_GEOM, c.geom1),
                mujoco.mj_id2name(env.model, mujoco.mjtObj.mjOBJ_GEOM, c.geom2),
            )
        )
        for c in env.data.contact[: env.data.ncon]
    }
    assert frozenset(("panda_link7_col0", "obstacle_camera")) in names
    assert env.robot_clearances()["clearance"] <= 0.0
    env.close()


def test_v2_teacher_holds_at_the_seat_and_redoes_a_close_link(caplog):
    """Demonstration seed 7 (set 0's closest link: link 7 passes the camera ~1.5 mm away while
    approaching) -- v1 ends at the first seated step, within the 0.3 mm success threshold but above the
    seat; v2 records 0.5 s more with the board seated and ends at the seat; with the link limit raised
    above seed 7's clearance the candidate is discarded, counted, and seed 8 recorded instead."""
    caplog.set_level(logging.ERROR)
    kw = {"progress": False, "seed": 7}
    env = PCBInsertionEnv(version="v2")
    env.reset(seed=0)
    rep1: dict = {}
    (d1,) = record_demonstrations("pcb_insertion", 1, task_kwargs={"version": "v1"}, report=rep1, **kw).demos
    rep2: dict = {}
    (d2,) = record_demonstrations("pcb_insertion", 1, task_kwargs={"version": "v2"}, report=rep2, **kw).demos
    assert d1.success and d2.success
    z1 = env.ee_to_fixture(d1.ee_position.numpy(), d1.ee_quaternion.numpy())[:, 2]
    z2 = env.ee_to_fixture(d2.ee_position.numpy(), d2.ee_quaternion.numpy())[:, 2]
    assert 0.0001 < z1[-1] < 0.0003  # v1: at the success threshold (0.3 mm)
    assert abs(z2[-1]) < 0.00005  # v2: at the seat
    assert (z2[-51:] < 0.0003).all() and not (z2[-52:] < 0.0003).all()  # 0.5 s seated, then it ends
    # the first len(d1) steps are the same recording (v1 stopped where v2's hold starts)
    np.testing.assert_allclose(z2[: len(z1)], z1, atol=1e-12)
    assert "robot_obstacles" not in rep1["clearances"][0]["approach"] and "robot_clearance" not in rep1
    closest = rep2["clearances"][0]["approach"]["robot_obstacles"]
    assert 0.0005 <= closest < 0.003 and rep2["robot_clearance"] == 0.0005
    assert rep2["clearances"][0]["robot_pair"] == "panda_link7_col0 / obstacle_camera"
    assert rep2["discarded"] == []
    rep3: dict = {}
    record_demonstrations(
        "pcb_insertion", 1, task_kwargs={"version": "v2"}, report=rep3, robot_clearance=closest + 1e-6, **kw
    )
    (disc,) = rep3["discarded"]
    assert disc["seed"] == 7 and disc["feature"] == "robot_obstacles"
    assert disc["clearance"] == pytest.approx(closest, abs=1e-12)
    assert disc["pair"] == "panda_link7_col0 / obstacle_camera" and rep3["seeds"] == [8]
    with pytest.raises(ValueError, match="does not check the robot's links"):
        record_demonstrations(
            "pcb_insertion", 1, progress=False, task_kwargs={"version": "v1"}, robot_clearance=0.001
        )
