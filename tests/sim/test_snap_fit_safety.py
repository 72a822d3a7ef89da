"""Issue 16, "tried first, as a new user would": the snap-fit's action scale, force limits and the
safety limits of seed 002 sec. III-C (joint-torque ranges, commanded joint offsets, EE workspace).

Regression tests: before the fix one joint offset of the action bound (0.02 rad) moved the cover by
10-12 mm (joints 1-4), the excessive-force limit was 100 N (the paper's reference forces are ~3 N
along z, 2 N along x / y), and a saturated actor (what SB3's DDPG produces once it starts learning)
ended 4 of 10 episodes in ``excessive_force`` within 3-4 steps.
"""

from __future__ import annotations

import logging

import mujoco
import numpy as np
import pytest

from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.sim.tasks.snap_fit import (
    JOINT_TORQUE_RANGE,
    SnapWorkspace,
    cover_corner_jacobians,
    resolved_rate_action,
)

logging.getLogger("lfd_torch.sim.tasks.base").setLevel(logging.ERROR)


def test_largest_joint_offset_moves_no_cover_corner_more_than_max_cover_step():
    env = SnapFitEnv(start_mode="above")  # the bound is defined at the nominal (aligned) start
    env.reset(seed=0, options={"initial_offset": (0.0, 0.0, 0.0)})
    jac = cover_corner_jacobians(env)  # (4 corners, 3, 7)
    move = np.linalg.norm(jac, axis=1) * env.action_space.high  # (4, 7) [m] per joint at its bound
    assert move.max() <= env.max_cover_step * 1.05, np.round(move.max(0) * 1e3, 2)
    assert env.max_cover_step == pytest.approx(0.002)
    # each bound is the smaller of the two rules: the cover step, half the torque range over K_j
    lever = np.linalg.norm(jac, axis=1).max(0)
    half = 0.5 * np.abs(np.asarray(JOINT_TORQUE_RANGE)).min(1) / env.driver.joint_controller.stiffness
    np.testing.assert_allclose(env.max_joint_offset, np.minimum(env.max_cover_step / lever, half), rtol=1e-9)


def test_force_limit_is_a_few_times_the_snap_force_not_100_n():
    env = SnapFitEnv()
    assert env.cfg.force_limit == pytest.approx(40.0)
    assert env.force_band == (0.0, 40.0)


def test_saturated_actor_rarely_ends_in_excessive_force_within_five_steps():
    env = SnapFitEnv()
    rng = np.random.default_rng(0)
    early_force = 0
    for ep in range(10):
        env.reset(seed=ep)
        s = rng.choice([-1.0, 1.0], size=7)
        n, done = 0, False
        while not done and n < 20:
            _, _, te, tr, info = env.step(s * env.action_space.high)
            n, done = n + 1, te or tr
        early_force += int(info["failure_reason"] == "excessive_force" and n <= 5)
    assert early_force <= 1  # before the fix: 4 of these 10 (in 3-4 steps, 100-108 N)


def test_episode_starts_in_contact_after_the_switch_rule():
    env = SnapFitEnv()
    _, info = env.reset(seed=3)
    assert info["contact_switch"]["fired"]
    assert abs(info["contact_switch"]["f_z"]) > env.contact_force
    assert abs(info["contact_switch"]["p_z"]) < env.contact_height


def test_joint_torque_range_violation_ends_episode_as_logged_failure():
    env = SnapFitEnv(max_joint_offset=0.05)  # a wider bound: push joint 2 (down) into the base hard
    env.reset(seed=0, options={"initial_offset": (0.004, 0.0, 0.0)})  # on the wall top: no way down
    info, r = {}, 0.0
    for _ in range(20):
        a = np.zeros(7)
        a[1], a[3] = 0.05, -0.05
        _, r, te, tr, info = env.step(a)
        if te or tr:
            break
    assert te and info["failure_reason"] == "joint_torque_limit", info["failure_reason"]
    assert "tau_" in info["failure_detail"]
    assert -1.0 <= r < 0.0  # eq. 6 failure reward


def test_joint_torque_ranges_are_the_papers_and_tau7_is_set():
    lo, hi = np.asarray(JOINT_TORQUE_RANGE).T
    np.testing.assert_array_equal(lo[:6], [-10, -10, -10, -7, -10, -10])
    np.testing.assert_array_equal(hi[:6], [10, 25, 10, 5, 10, 10])
    assert lo[6] < 0 < hi[6]


def test_leaving_the_ee_workspace_ends_episode_as_left_workspace():
    env = SnapFitEnv(workspace=SnapWorkspace(lateral=0.004, above=0.02))
    env.reset(seed=0)
    info = {}
    for _ in range(20):
        a = np.zeros(7)
        a[0] = env.action_space.high[0]  # joint 1 swings the cover sideways, out of the pocket
        _, _, te, tr, info = env.step(a)
        if te or tr:
            break
    assert info["failure_reason"] in ("left_workspace", "joint_torque_limit")
    env2 = SnapFitEnv(workspace=SnapWorkspace(lateral=0.004, above=0.02), joint_torque_range=None)
    env2.reset(seed=0)
    for _ in range(20):
        a = np.zeros(7)
        a[0] = env2.action_space.high[0]
        _, _, te, tr, info = env2.step(a)
        if te or tr:
            break
    assert info["failure_reason"] == "left_workspace" and "lateral" in info["failure_detail"]


def test_table_camera_is_fixed_in_the_world_and_sees_the_moved_base():
    env = SnapFitEnv()
    env.reset(seed=0, options={"goal": ((0.52, 0.01, 0.008), 0.0)})
    t = env.camera_parameters(camera="table_cam")["T_world_cam"]
    cam = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, "table_cam")
    assert env.model.cam_bodyid[cam] == 0  # world body
    np.testing.assert_allclose(t[:3, 3], [0.5, 0.0, 0.458], atol=1e-9)


def test_the_task_is_solvable_within_the_bounds_by_a_resolved_rate_policy():
    """A scripted policy within the action bounds and safety limits latches the cover: the env is
    learnable (11 of 12 starts when this was written, in 8-11 steps, peak 12-19 N)."""
    env = SnapFitEnv()
    ok = 0
    for ep in range(12):
        env.reset(seed=ep)
        for _ in range(env.step_max):
            _, _, te, tr, info = env.step(resolved_rate_action(env, 0.002))
            if te or tr:
                break
        ok += int(info["success"])
    assert ok >= 10
