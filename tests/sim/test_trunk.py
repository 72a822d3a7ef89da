"""The trunk robot (seed 004): model, constant-curvature comparison, Jacobian, control, compliance,
teaching. Real MuJoCo physics throughout."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from lfd_torch.geometry.quat_np import quat_slerp, rotation_error
from lfd_torch.sim.trunk import TRUNK_ENV_IDS
from lfd_torch.sim.trunk.env import NOMINAL_START, TrunkReachEnv, TrunkTrackEnv, cc_lengths
from lfd_torch.sim.trunk.model import (
    TrunkSpec,
    build_trunk_model,
    constant_curvature_fk,
    segment_cc_parameters,
)
from lfd_torch.sim.trunk.teacher import KinestheticTeacher, make_teacher_env, measure_compliance, posture_hold


@pytest.fixture(scope="module")
def env() -> TrunkReachEnv:
    return TrunkReachEnv(randomize_goal=False)


def test_model_has_three_segments_of_three_tendon_chambers():
    spec = TrunkSpec()
    m = build_trunk_model(spec)
    assert m.ntendon == 9 and m.nu == 9
    assert m.njnt == 2 * 3 * spec.n_links  # ball + slide per link
    assert np.allclose(m.actuator_ctrlrange, [spec.length_range] * 9)


def test_cc_lengths_invert_segment_cc_parameters():
    params = np.array([[0.21, 0.4, 0.3], [0.19, 0.2, -2.0], [0.2, 0.5, 2.5]])
    u = cc_lengths(params)
    for s in range(3):
        L, th, ph = segment_cc_parameters(u[3 * s : 3 * s + 3], TrunkSpec().radii[s])
        assert np.allclose(
            [L, th, np.cos(ph), np.sin(ph)],
            [params[s, 0], params[s, 1], np.cos(params[s, 2]), np.sin(params[s, 2])],
        )


def test_chain_tip_is_close_to_constant_curvature_kinematics_on_random_actuations():
    """Without gravity the chain of equal springs bends uniformly: its tip orientation is the CC
    model's (of its measured chamber lengths) within 1 deg; the position within 2 cm (the chain is a
    polygon of 6 chords per segment, the CC arc is not; 20 actuations: mean 9 mm, max 15 mm)."""
    spec = replace(TrunkSpec(), gravity=0.0)
    e = TrunkReachEnv(spec=spec, randomize_goal=False)
    rng = np.random.default_rng(1)
    for _ in range(3):
        p, q = e.settle(rng.uniform(0.14, 0.26, 9), 3.0)
        pc, qc = constant_curvature_fk(e.chamber_lengths(), spec)
        assert np.linalg.norm(p - pc) < 0.02
        assert np.degrees(np.linalg.norm(rotation_error(qc, q))) < 1.0


def test_pose_jacobian_matches_settled_finite_differences(env):
    u = cc_lengths(NOMINAL_START)
    env.settle(u)
    J = env.pose_jacobian()
    p0, q0 = env.equilibrium_pose(u)
    Jfd = np.zeros((6, 9))
    for i in range(9):
        v = u.copy()
        v[i] += 2e-3
        p, q = env.equilibrium_pose(v)
        Jfd[:3, i] = (p - p0) / 2e-3
        Jfd[3:, i] = rotation_error(q, q0) / 2e-3
    assert np.linalg.norm(J - Jfd) / np.linalg.norm(Jfd) < 0.1


def test_task_space_control_follows_a_pose_reference_to_the_goal(env):
    env.reset(seed=0)
    (ps, qs), (pg, qg) = env.start_pose, env.goal_pose
    T, dt = 4.0, env.dt
    worst = 0.0
    for k in range(int(6.0 / dt)):
        s = min(k * dt / T, 1.0)
        sm = 10 * s**3 - 15 * s**4 + 6 * s**5
        sd = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if k * dt < T else 0.0
        p = ps + (pg - ps) * sm
        a = np.concatenate([p, quat_slerp(qs, qg, sm), (pg - ps) * sd, rotation_error(qg, qs) * sd])
        _, _, term, _, info = env.step(a)
        assert not term
        worst = max(worst, float(np.linalg.norm(env.ee_pose()[0] - p)))
    assert info["position_error"] < 0.005 and info["orientation_error_deg"] < 2.0
    assert info["success"]
    assert worst < 0.03


def test_compliance_is_a_few_centimetres_per_newton(env):
    c = measure_compliance(env, env.trunk_spec.rest_lengths)
    assert 0.005 < c["compliance_x"] < 0.05
    assert c["compliance_x"] == pytest.approx(c["compliance_y"], rel=1e-3)  # symmetric straight trunk
    assert 0 < c["compliance_z"] < c["compliance_x"]  # axially stiffer


def test_taught_posture_holds_after_release_and_springs_back_without_compliance():
    u = cc_lengths(NOMINAL_START)
    on = posture_hold(
        TrunkReachEnv(randomize_goal=False, action_mode="lengths", compliance=True), u, [2.0, 0, 0]
    )
    off = posture_hold(TrunkReachEnv(randomize_goal=False, action_mode="lengths"), u, [2.0, 0, 0])
    assert on["posture_updates"] > 0 and off["posture_updates"] == 0
    assert on["pushed"] > 5 * off["pushed"]  # the trunk yields to the hand
    assert on["drift"] < 0.05 * on["pushed"]  # ... and keeps the taught posture after release
    assert off["after"] < 0.1 * off["pushed"]  # without the compliance mode it springs back


def test_kinesthetic_demonstration_reaches_the_goal_frame():
    env = make_teacher_env("trunk_reach", 50.0, {"randomize_goal": True})
    rec = KinestheticTeacher(env).demonstrate_reach(3)
    assert rec["final_position_error"] < 0.01 and rec["final_orientation_error_deg"] < 6.0
    assert rec["posture_updates"] > 10
    assert np.allclose(np.linalg.norm(rec["ee_quaternion"], axis=1), 1.0)
    assert (np.sum(rec["ee_quaternion"][1:] * rec["ee_quaternion"][:-1], axis=1) > 0).all()


def test_gym_ids_are_registered_and_runner_kwargs_accepted():
    import lfd_torch.sim  # noqa: F401

    for task, env_id in TRUNK_ENV_IDS.items():
        e = gym.make(
            env_id,
            robot="trunk",
            policy_rate=50.0,
            max_episode_time=1.0,
            force_limit=60.0,
            abort_on_collision=False,
            randomize_goal=False,
        ).unwrapped
        assert e.task == task and e.dt == pytest.approx(0.02)


@pytest.mark.parametrize("cls", [TrunkReachEnv, TrunkTrackEnv])
def test_env_checker_passes(cls):
    from gymnasium.utils.env_checker import check_env

    check_env(cls(track_duration=1.0) if cls is TrunkTrackEnv else cls(), skip_render_check=True)


def test_bad_input_is_named(env):
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"goal": 1})
    with pytest.raises(ValueError, match="start_lengths"):
        env.reset(options={"start_lengths": [0.2] * 8})
    with pytest.raises(ValueError, match="goal_pose"):
        env.reset(options={"goal_pose": (1, 2)})
    with pytest.raises(TypeError, match="unknown trunk env option"):
        TrunkReachEnv(policy_rat=5.0)
    with pytest.raises(ValueError, match="robot='trunk'"):
        TrunkReachEnv(robot="panda")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="13"):
        env.step(np.zeros(9))
    with pytest.raises(RuntimeError, match="reset"):
        TrunkReachEnv(randomize_goal=False).step(np.zeros(13))


def test_tracking_env_cup_trajectory_is_deterministic_and_reachable():
    e = TrunkTrackEnv(randomize_goal=False, track_duration=2.0)
    e.reset(options={"cup_seed": 5})
    a = e.cup_trajectory[1].copy()
    e.reset(options={"cup_seed": 5})
    assert np.array_equal(a, e.cup_trajectory[1])
    e.reset(options={"cup_seed": 6})
    assert not np.allclose(a, e.cup_trajectory[1])
    # the start posture puts the EE near the first target
    assert np.linalg.norm(e.initial_pose[0] - e.target_pose(0.0)[0]) < 0.03
    with pytest.raises(ValueError, match="cup_trajectory"):
        e.reset(options={"cup_trajectory": (np.zeros((3, 2)), np.zeros((3, 4)))})
