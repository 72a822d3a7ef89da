"""Task envs: registration, Gymnasium API, seeding, rates, failure reasons, observations, rewards."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lfd_torch.sim  # noqa: F401  (registers the ids)
from lfd_torch.sim import ENV_IDS
from lfd_torch.sim.tasks import (
    FailureReason,
    PCBInsertionEnv,
    PegInHoleEnv,
    SnapFitEnv,
    TaskConfig,
    euler_xyz_from_mat,
)
from lfd_torch.sim.tasks.base import TASK_CONFIG_DEFAULTS, quat_to_mat


def _pose_action(env, p, q, phase=1.0, ff=None):
    return np.concatenate([p, q, np.zeros(6) if ff is None else ff, [phase]])


@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_env_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_unwrapped_exposes_model_data_and_info_keys(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    assert isinstance(env.unwrapped.model, mujoco.MjModel)
    assert isinstance(env.unwrapped.data, mujoco.MjData)
    assert env.unwrapped.model.opt.timestep == pytest.approx(1e-3)  # 1 kHz physics
    assert env.observation_space.contains(obs)
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    for key in (
        "success",
        "failure_reason",
        "insertion_depth",
        "collisions",
        "first_collision",
        "collision_step",
        "max_force",
        "wrench",
        "time",
    ):
        assert key in info
    assert info["failure_reason"] in {f.value for f in FailureReason}
    assert np.isfinite(r)
    env.close()


@pytest.mark.parametrize("cls", [PCBInsertionEnv, PegInHoleEnv, SnapFitEnv])
def test_seeded_resets_are_reproducible(cls):
    env = cls()
    o1, _ = env.reset(seed=11)
    p1 = env.initial_pose[0].copy()
    o2, _ = env.reset(seed=11)
    np.testing.assert_allclose(o1, o2)
    np.testing.assert_allclose(p1, env.initial_pose[0])
    env.reset(seed=12)
    assert not np.allclose(p1, env.initial_pose[0])


def test_importing_sim_does_not_import_lerobot():
    code = (
        "import sys, lfd_torch.sim; "
        "print(any(m == 'lerobot' or m.startswith('lerobot.') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_rates_are_configurable():
    # terminate_on_success=False: a step always runs its full 1 / policy_rate (no early end on success)
    env = PegInHoleEnv(policy_rate=5.0, controller_rate=500.0, terminate_on_success=False)
    assert env.n_substeps == 200 and env.controller_every == 2
    env.reset(seed=0, options={"initial_error": {"angle_deg": 0.0}})
    for k in range(1, 4):
        t0 = env.data.time
        _, _, terminated, truncated, info = env.step(np.array([0, 0, 25.0, 0, 0]))
        assert info["failure_reason"] == "none" and not terminated and not truncated
        assert env.data.time - t0 == pytest.approx(0.2, abs=1e-9)  # 200 steps of 1 ms physics
        assert info["time"] == pytest.approx(0.2 * k, abs=1e-9)
    with pytest.raises(ValueError):
        PegInHoleEnv(policy_rate=3.0)


def test_peg_initial_error_is_exact():
    env = PegInHoleEnv()
    env.reset(
        seed=0, options={"initial_error": {"lateral": (1e-4, -5e-5), "angle_deg": 3.0, "axis_deg": 90.0}}
    )
    p = env.part_in_fixture()
    assert p[0] == pytest.approx(1e-4, abs=2e-5) and p[1] == pytest.approx(-5e-5, abs=2e-5)
    r = env.part_rotation_in_fixture()
    assert np.degrees(np.arccos(np.clip(r[2, 2], -1, 1))) == pytest.approx(3.0, abs=0.05)


def test_peg_fixed_force_insertion_succeeds_and_reward_follows_eq8():
    env = PegInHoleEnv()
    obs, info0 = env.reset(seed=0, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": 0.0}})
    assert obs.shape == (7,)
    rewards, info, term, trunc = [], {}, False, False
    for _ in range(10):
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.0, 25.0, 0.0, 0.0]))
        rewards.append(r)
        if term:
            break
    assert info["success"] and term and not trunc
    assert info["insertion_depth"] >= env.goal_depth
    # p_z is the tip depth clipped to [0, H], H = goal depth (issue 11)
    assert obs[5] == pytest.approx(env.mdp_depth(info["insertion_depth"]))
    # eq. 8-9: sum of -1/N_max + delta p_z / H over the steps, plus r_end = +1 at success
    dp = env.mdp_depth(info["insertion_depth"]) - env.mdp_depth(info0["insertion_depth"])
    expected = -len(rewards) / env.n_max + dp / env.goal_depth + 1.0
    assert sum(rewards) == pytest.approx(expected, abs=1e-9)


def test_timeout_is_truncation_with_reason():
    env = PegInHoleEnv(max_episode_time=1.0, action_mode="pose")
    env.reset(seed=0)
    p, q = env.driver.ee_pose()
    info, term, trunc = {}, False, False
    for _ in range(10):
        _, _, term, trunc, info = env.step(_pose_action(env, p, q))
        if term or trunc:
            break
    assert trunc and not term
    assert info["failure_reason"] == "timeout" and not info["success"]


def test_excessive_force_terminates():
    env = PegInHoleEnv(action_mode="pose", policy_rate=10.0, force_limit=15.0)
    env.reset(seed=0, options={"initial_error": {"angle_deg": 0.0}})
    # drive the peg 20 mm into the hole floor region at once: far beyond the force limit
    p_goal, q = env.fixture_to_ee_pose(np.array([0.0, 0.0, -0.045]))
    info, term = {}, False
    for _ in range(30):
        _, _, term, trunc, info = env.step(_pose_action(env, p_goal, q))
        if term or trunc:
            break
    assert term and info["failure_reason"] == "excessive_force"


def test_instability_is_a_logged_failure_not_a_crash():
    env = PegInHoleEnv(action_mode="pose")
    env.reset(seed=0)
    env.data.qvel[:] = 1e6  # physics blow-up
    obs, r, term, trunc, info = env.step(_pose_action(env, *env.driver.ee_pose()))
    assert term and info["failure_reason"] == "physics_instability"
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    assert np.all(np.isfinite(env.data.qpos))
    with pytest.raises(RuntimeError):
        env.step(_pose_action(env, *env.driver.ee_pose()))
    # NaN actions are caught too
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.full(14, np.nan))
    assert term and info["failure_reason"] == "physics_instability"
    # ... and one infinite entry among finite ones, of either sign
    for bad in (np.inf, -np.inf):
        env.reset(seed=0)
        a = _pose_action(env, *env.driver.ee_pose())
        a[8] = bad
        obs, r, term, trunc, info = env.step(a)
        assert term and info["failure_reason"] == "physics_instability"
        assert info["failure_detail"] == "non-finite action"


def _drive_into_post(abort: bool):
    env = PCBInsertionEnv(abort_on_collision=abort, policy_rate=50.0, max_episode_time=4.0)
    env.reset(seed=0)
    post = env.fixture_pos + np.array([-0.09, 0.19, 0.0])
    p0, q0 = env.initial_pose
    target = np.array([post[0], post[1], 0.12])  # straight through the camera holder's post
    info, term, trunc, k = {}, False, False, 0
    for k in range(200):
        a = min(1.0, (k + 1) / 60)
        _, _, term, trunc, info = env.step(_pose_action(env, p0 + a * (target - p0), q0, phase=0.0))
        if term or trunc:
            break
    return env, info, term, trunc, k


def test_unexpected_collision_is_reported_with_time_and_pair():
    env, info, term, trunc, _ = _drive_into_post(abort=False)
    assert info["collided"] and info["first_collision"] is not None
    ev = info["first_collision"]
    assert "obstacle_post" in (ev["geom1"], ev["geom2"]) or "obstacle_camera" in (ev["geom1"], ev["geom2"])
    assert ev["time"] > 0 and ev["physics_step"] > 0
    assert not term or info["failure_reason"] != "unexpected_collision"


def test_abort_on_first_unexpected_collision_reports_the_step():
    env, info, term, trunc, k = _drive_into_post(abort=True)
    assert term and info["failure_reason"] == "unexpected_collision"
    assert info["collision_step"] == k
    assert len(info["collisions"]) >= 1


def test_goal_pose_can_vary():
    env = PCBInsertionEnv(randomize_goal=True)
    env.reset(seed=1)
    g1 = env.goal_pos.copy()
    env.reset(seed=2)
    assert np.linalg.norm(env.goal_pos - g1) > 1e-3
    env.reset(seed=0, options={"goal": (np.array([0.46, 0.02, env._fixture_pos0[2]]), np.radians(10.0))})
    assert env.fixture_pos[1] == pytest.approx(0.02)
    # the pre-assembly pose moves with the goal
    p_pre, _ = env.pre_assembly_pose()
    assert np.linalg.norm(p_pre[:2] - env.goal_pos[:2]) < 0.03


def test_snap_fit_26d_state_and_euler_convention():
    env = SnapFitEnv()
    obs, info = env.reset(seed=0)
    assert obs.shape == (26,)
    np.testing.assert_allclose(obs[:7], env.driver.joint_positions())
    np.testing.assert_allclose(obs[14:17], env.data.site_xpos[env.driver.ee_site])
    r = env.data.site_xmat[env.driver.ee_site].reshape(3, 3)
    a, b, g = obs[17:20]
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
    np.testing.assert_allclose(rz @ ry @ rx, r, atol=1e-9)
    # the joint-offset action moves the joint target
    q0 = env.driver.joint_positions()
    env.step(np.full(7, 0.01))
    assert np.linalg.norm(env.driver.joint_positions() - q0) > 1e-3
    assert "in_contact" in env.step(np.zeros(7))[4]


def test_euler_xyz_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        r = quat_to_mat(q)
        a, b, g = euler_xyz_from_mat(r)
        rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
        rz = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
        np.testing.assert_allclose(rz @ ry @ rx, r, atol=1e-9)


def test_snap_fit_press_latches_and_rewards_eq5():
    env = SnapFitEnv(action_mode="pose", policy_rate=20.0, max_episode_time=10.0)
    env.reset(seed=0, options={"initial_offset": (0.001, -0.001, 2.0)})
    info, r, term, n = {}, 0.0, False, 0
    contact_seen = False
    zs = np.concatenate([np.linspace(0.016, -0.0025, 80), np.full(60, -0.0025)])
    for z in zs:
        n += 1
        p, q = env.fixture_to_ee_pose(np.array([0.0, 0.0, z]))
        _, r, term, trunc, info = env.step(_pose_action(env, p, q))
        contact_seen |= info["in_contact"]
        if term or trunc:
            break
    assert info["success"] and term and contact_seen
    assert np.all(info["latch_positions"] < 0.5 * env.snap.latch_overlap)
    assert r == pytest.approx(1.0 - n / env.step_max)


def test_snap_fit_failure_reward_eq6_is_negative():
    env = SnapFitEnv(max_episode_time=2.0)
    env.reset(seed=0)
    info, r = {}, 0.0
    for _ in range(10):
        _, r, term, trunc, info = env.step(np.zeros(7))
        if term or trunc:
            break
    assert trunc and info["failure_reason"] == "timeout"
    assert -1.0 <= r < 0.0


def test_snap_fit_camera_parameters():
    env = SnapFitEnv()
    env.reset(seed=0)
    cam = env.camera_parameters()
    k, t = cam["K"], cam["T_world_cam"]
    # the base centre projects to the image centre (camera straight above it)
    pc = t[:3, :3].T @ (env.fixture_pos - t[:3, 3])
    uvw = k @ np.array([pc[0], -pc[1], -pc[2]])
    np.testing.assert_allclose(uvw[:2] / uvw[2], [320, 240], atol=1e-6)


def test_pcb_scripted_insertion_succeeds():
    env = PCBInsertionEnv()
    env.reset(seed=1)
    p0, q0 = env.initial_pose
    p_pre, q_pre = env.pre_assembly_pose()
    info = {}
    for k in range(100):
        a = min(1.0, (k + 1) / 80)
        a = a * a * (3 - 2 * a)
        qi = q0 * (1 - a) + q_pre * a
        env.step(_pose_action(env, p0 * (1 - a) + p_pre * a, qi / np.linalg.norm(qi), phase=0.0))
    zs = env.spec_scene.params["slide_height"]
    path = [np.array([-0.012, 0.0, z]) for z in np.linspace(env.pre_assembly_point()[2], zs, 60)]
    path += [np.array([x, 0.0, zs]) for x in np.linspace(-0.012, 0.0, 40)] + [np.array([0.0, 0.0, zs])] * 30
    path += [np.array([0.0, 0.0, -0.0015])] * 60
    term = False
    for pf in path:
        p, q = env.fixture_to_ee_pose(pf)
        _, _, term, trunc, info = env.step(
            _pose_action(env, p, q, ff=np.array([0, 0, 6.0, 0, 0, 0]) if pf[2] < 0 else None)
        )
        if term:
            break
    assert term and info["success"] and not info["collided"]
    assert info["insertion_depth"] == pytest.approx(env.pcb.wall_height, abs=4e-4)


def test_floating_robot_variant_runs():
    env = PCBInsertionEnv(robot="floating")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (33,)
    np.testing.assert_allclose(obs[-14:], 0.0)
    env.step(_pose_action(env, *env.driver.ee_pose(), phase=0.0))
    with pytest.raises(ValueError):
        SnapFitEnv(robot="floating")  # default joint-offset actions need the robot
    with pytest.raises(ValueError):
        PegInHoleEnv(action_mode="nope")
    assert TaskConfig().robot is None  # None = the task's default
    assert PegInHoleEnv().cfg.robot == TASK_CONFIG_DEFAULTS["robot"] == "panda"


def _fixed_force_episode(angle_deg: float, max_time: float) -> dict:
    env = PegInHoleEnv(max_episode_time=max_time)
    env.reset(
        seed=0, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": angle_deg, "axis_deg": 30.0}}
    )
    info: dict = {}
    while True:
        *_, term, trunc, info = env.step(np.array([0.0, 0.0, 25.0, 0.0, 0.0]))
        if term or trunc:
            return info


def test_fixed_force_baseline_succeeds_at_small_and_jams_at_large_angular_error():
    small = _fixed_force_episode(1.0, 5.0)
    assert small["success"]
    large = _fixed_force_episode(7.0, 3.0)
    assert not large["success"] and large["failure_reason"] == "timeout"
    assert 0.0 < large["insertion_depth"] < 0.01  # jammed near the entry


def test_render_rgb_array():
    env = PegInHoleEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8 and img.std() > 1.0
    env.close()


def test_transfer_peg_is_larger_lighter_and_inserts():
    env = PegInHoleEnv("alu30")
    assert env.peg.radius == pytest.approx(0.015) and env.peg.material == "aluminium"
    assert env.spec_scene.params["mass"] < 0.2
    env.reset(seed=0, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": 0.0}})
    info: dict = {}
    for _ in range(10):
        *_, term, trunc, info = env.step(np.array([0.0, 0.0, 25.0, 0.0, 0.0]))
        if term or trunc:
            break
    assert info["success"]


def test_ee_to_fixture_inverts_fixture_to_ee_pose():
    from lfd_torch.sim.tasks.base import quat_from_axis_angle

    env = PCBInsertionEnv()
    env.reset(seed=0, options={"goal": (np.array([0.47, -0.01, env._fixture_pos0[2]]), np.radians(12.0))})
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(6, 3)) * 0.02
    rots = [quat_from_axis_angle(rng.normal(size=3), 0.1 * i) for i in range(len(pts))]
    poses = [env.fixture_to_ee_pose(p, q) for p, q in zip(pts, rots, strict=True)]
    back = env.ee_to_fixture(np.stack([p for p, _ in poses]), np.stack([q for _, q in poses]))
    np.testing.assert_allclose(back, pts, atol=1e-12)
    with pytest.raises(ValueError, match="q_ee"):
        env.ee_to_fixture(np.zeros((2, 3)), np.zeros((3, 4)))
    env.close()


def test_pin_margins_of_a_descend_slide_press_path():
    env = PCBInsertionEnv()
    s = env.pcb
    z_slide = s.pin_height + 1e-4  # 0.1 mm above the pin tops
    descend = np.stack([np.full(20, -s.slide), np.zeros(20), np.linspace(0.03, z_slide, 20)], -1)
    slide = np.stack([np.linspace(-s.slide, 0.0, 20), np.zeros(20), np.full(20, z_slide)], -1)
    press = np.stack([np.full(10, 1e-4), np.zeros(10), np.linspace(z_slide, 0.0, 10)], -1)
    m = env.pin_margins(np.concatenate([descend, slide, press]))
    assert m.over_pins == pytest.approx(1e-4)
    assert m.drop_offset == pytest.approx(1e-4)
    assert m.pin_clearance == pytest.approx(s.clearance / 2)
    # a dip into the pin tops before the slide reads negative
    dipped = descend.copy()
    dipped[-1, 2] = s.pin_height - 5e-5
    assert env.pin_margins(np.concatenate([dipped, slide, press])).over_pins == pytest.approx(-5e-5)
    # no crossing of the pin-top height: NaN, not a made-up number
    assert np.isnan(env.pin_margins(descend).drop_offset)
    with pytest.raises(ValueError, match="part_points"):
        env.pin_margins(np.zeros((1, 3)))
    env.close()
