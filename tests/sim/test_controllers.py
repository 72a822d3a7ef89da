"""Controllers on the simulated Panda: Cartesian impedance (seed 000 eq. 10), admittance (seed 003
eq. 1-3) and joint impedance with the joint-offset action (seed 002 eq. 2). Physics at 1 kHz."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lfd_torch.geometry.quat_np import rotation_error
from lfd_torch.sim.controllers import (
    AdmittanceController,
    CartesianImpedanceController,
    ImpedanceGains,
    JointImpedanceController,
)
from lfd_torch.sim.robot import (
    Q_HOME,
    PandaHandles,
    contact_wrench,
    contact_wrench_from_contacts,
    ee_pose,
    load_scene,
    set_joint_state,
    solve_ik,
)

DOWN = np.array([0.0, 1.0, 0.0, 0.0])
PEG = '<geom name="peg" type="cylinder" size="0.01 0.03" pos="0 0 0.03" density="7800"/>'
FLOOR = '<geom name="floor" type="plane" size="2 2 0.1"/>'
TABLE = FLOOR + '<geom name="table" type="box" pos="0.45 0 0.2" size="0.15 0.15 0.2"/>'  # top at z = 0.4
WALL = (
    FLOOR + '<geom name="wall" type="box" pos="0.62 0 0.19" size="0.02 0.2 0.19"/>'
)  # face x = 0.60, top z = 0.38


def _robot_at(world: str, pos: np.ndarray, quat: np.ndarray = DOWN) -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = load_scene(world, PEG)
    d = mujoco.MjData(m)
    res = solve_ik(m, pos, quat)
    assert res.success
    set_joint_state(m, d, res.q)
    return m, d


def _push_at_ee(m: mujoco.MjModel, d: mujoco.MjData, force: np.ndarray) -> None:
    """External force applied exactly at the EE site point (into qfrc_applied)."""
    h = PandaHandles.from_model(m)
    d.qfrc_applied[:] = 0.0
    mujoco.mj_applyFT(
        m, d, force, np.zeros(3), d.site_xpos[h.ee_site_id], m.body("held_part").id, d.qfrc_applied
    )


def test_impedance_tracks_pose_sub_mm_with_gravity_compensation() -> None:
    m, d = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
    ctrl = CartesianImpedanceController(m)
    rot = np.array([math.cos(0.15), 0.0, 0.0, math.sin(0.15)])  # 0.3 rad about world z
    target_q = np.empty(4)
    mujoco.mju_mulQuat(target_q, rot, DOWN)
    target_p = np.array([0.5, 0.1, 0.3])
    ctrl.set_target(target_p, target_q)
    ctrl.step(d, 3000)
    mujoco.mj_forward(m, d)
    p, q = ee_pose(m, d)
    assert np.linalg.norm(p - target_p) < 1e-3  # sub-mm
    assert np.linalg.norm(rotation_error(target_q, q)) < 1e-3
    # without gravity compensation the arm sags by several mm
    m2, d2 = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
    c2 = CartesianImpedanceController(m2, gravity_compensation=False)
    c2.set_target(target_p, target_q)
    c2.step(d2, 3000)
    mujoco.mj_forward(m2, d2)
    assert np.linalg.norm(ee_pose(m2, d2)[0] - target_p) > 2e-3


def test_gain_switch_online_without_stopping() -> None:
    """Seed 000 sec. 3.2: K changes from approaching to assembling while the EE keeps moving."""
    m, d = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
    h = PandaHandles.from_model(m)
    ctrl = CartesianImpedanceController(m, ImpedanceGains.approaching())
    ctrl.hold_current_pose(d)
    p0 = ctrl.pos_d.copy()
    speeds = []
    jac = np.zeros((6, m.nv))
    for k in range(1500):  # target moves at 0.1 m/s along y for 1.5 s
        ctrl.set_target(p0 + np.array([0.0, 1e-4 * k, 0.0]))
        if k == 750:
            ctrl.set_gains(ImpedanceGains.assembling(), ramp_steps=20)
        ctrl.step(d)
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], h.ee_site_id)
        speeds.append(np.linalg.norm(jac[:3] @ d.qvel))
    speeds_arr = np.array(speeds)
    assert speeds_arr[700:900].min() > 0.05  # never stops around the switch (0.1 m/s commanded)
    assert np.allclose(np.diag(ctrl.stiffness), [3000] * 3 + [math.sqrt(3000)] * 3)
    # the static stiffness really halves: deflection under a 10 N push at the EE
    deflections = []
    for gains in (ImpedanceGains.approaching(), ImpedanceGains.assembling()):
        m, d = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
        c = CartesianImpedanceController(m, gains)
        c.hold_current_pose(d)
        target = c.pos_d.copy()
        for _ in range(2000):
            mujoco.mj_step1(m, d)
            _push_at_ee(m, d, np.array([10.0, 0.0, 0.0]))
            c(d)
            mujoco.mj_step2(m, d)
        mujoco.mj_forward(m, d)
        deflections.append(ee_pose(m, d)[0][0] - target[0])
    assert deflections[0] == pytest.approx(10.0 / 6000.0, rel=0.05)
    assert deflections[1] == pytest.approx(10.0 / 3000.0, rel=0.05)


def test_orientation_log_convention_and_shortest_path() -> None:
    q = DOWN
    rz = np.array([math.cos(0.1), 0.0, 0.0, math.sin(0.1)])  # 0.2 rad about z
    qd = np.empty(4)
    mujoco.mju_mulQuat(qd, rz, q)
    assert np.allclose(rotation_error(qd, q), [0, 0, 0.2], atol=1e-12)
    assert np.allclose(rotation_error(qd, q, full_angle=False), [0, 0, 0.1], atol=1e-12)  # seed 000 eq. 5
    assert np.allclose(rotation_error(-qd, q), [0, 0, 0.2], atol=1e-12)  # double cover
    m, d = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
    full = CartesianImpedanceController(m)
    half = CartesianImpedanceController(m, orientation_log="half")
    for c in (full, half):
        c.set_target(d.site("ee_site").xpos.copy(), qd)
    e_full, e_half = full.orientation_error(d), half.orientation_error(d)
    assert np.allclose(e_full, 2 * e_half) and np.allclose(e_full, [0, 0, 0.2], atol=1e-6)
    full.set_target(d.site("ee_site").xpos.copy(), -qd)  # sign flip of the target changes nothing
    t1 = full.compute(d).copy()  # compute returns its internal buffer
    full.set_target(d.site("ee_site").xpos.copy(), qd)
    assert np.allclose(t1, full.compute(d))


def test_feedforward_push_reproduces_demonstrated_push() -> None:
    """A demonstration presses the part onto the table; its recorded wrench, fed forward with eq. 10's
    ``-J^T w`` at a target on the surface, presses the same way (and in the air moves the part down)."""
    surface = np.array([0.45, 0.0, 0.46])  # peg tip on the table top
    # demonstration: the "teacher" pushes 15 N down (impedance target 2.5 mm below the surface)
    m, d = _robot_at(TABLE, surface + np.array([0, 0, 0.001]))
    demo = CartesianImpedanceController(m)
    demo.set_target(surface - np.array([0.0, 0.0, 15.0 / 6000.0]), DOWN)
    demo.step(d, 1500)
    w_demo = np.mean([(demo.step(d), contact_wrench(m, d))[1] for _ in range(200)], axis=0)
    assert w_demo[2] > 12.0  # environment pushes up on the part: f_z > 0
    # replay: target exactly on the surface, recorded wrench as feed-forward
    m, d = _robot_at(TABLE, surface + np.array([0, 0, 0.001]))
    rep = CartesianImpedanceController(m)
    rep.set_target(surface, DOWN, wrench_ff=w_demo)
    rep.step(d, 1500)
    w_rep = np.mean([(rep.step(d), contact_wrench(m, d))[1] for _ in range(200)], axis=0)
    assert w_rep[2] == pytest.approx(w_demo[2], rel=0.1)
    # without the feed-forward there is (almost) no push
    rep.set_feedforward(np.zeros(6))
    rep.step(d, 1000)
    assert contact_wrench(m, d)[2] < 3.0
    # in free air, the same feed-forward moves the part down (the way the teacher pushed)
    m, d = _robot_at(FLOOR, np.array([0.45, 0.0, 0.5]))
    air = CartesianImpedanceController(m)
    air.set_target(np.array([0.45, 0.0, 0.5]), DOWN, wrench_ff=np.array([0, 0, 15.0, 0, 0, 0]))
    air.step(d, 1500)
    mujoco.mj_forward(m, d)
    assert ee_pose(m, d)[0][2] == pytest.approx(0.5 - 15.0 / 6000.0, abs=3e-4)
    # and a lateral recorded wrench (environment pushing -x) moves it +x
    air.set_feedforward(np.array([-12.0, 0, 0, 0, 0, 0]))
    air.step(d, 1500)
    mujoco.mj_forward(m, d)
    assert ee_pose(m, d)[0][0] == pytest.approx(0.45 + 12.0 / 6000.0, abs=3e-4)


@pytest.mark.parametrize("fz", [20.0, 30.0])
def test_admittance_reaches_desired_force_on_table(fz: float) -> None:
    """Seed 003 fixed-force ("pure impedance") baseline: press down with f_z, starting 5 mm above."""
    m, d = _robot_at(TABLE, np.array([0.45, 0.0, 0.465]))
    c = AdmittanceController(m)
    c.reset(d)
    c.set_desired_wrench(np.array([0.0, 0.0, fz, 0.0, 0.0]))
    c.step(d, 2000)
    w = np.mean([(c.step(d), contact_wrench(m, d))[1] for _ in range(400)], axis=0)
    assert w[2] == pytest.approx(fz, abs=1.0)
    assert np.abs(w[:2]).max() < 1.5 and np.abs(w[3:5]).max() < 0.2
    assert c.inner_steps == 8  # 125 Hz over 1 kHz


def test_admittance_reaches_desired_force_against_wall() -> None:
    """Push +x into a wall: the environment pushes back along -x, desired f_x = -10 N (convention)."""
    m, d = _robot_at(WALL, np.array([0.58, 0.0, 0.40]))  # peg spans z 0.34..0.40, 1 cm from the wall
    c = AdmittanceController(m)
    c.reset(d)
    c.set_desired_wrench(np.array([-10.0, 0.0, 0.0, 0.0, 0.0]))
    c.step(d, 2500)
    w = np.mean([(c.step(d), contact_wrench(m, d))[1] for _ in range(400)], axis=0)
    assert w[0] == pytest.approx(-10.0, abs=1.0)
    # the sensor-based reading agrees with the exact contact sum, moments about the EE site included
    assert np.abs(contact_wrench(m, d) - contact_wrench_from_contacts(m, d)).max() < 0.3
    # in the air, a moment command tilts the part about the commanded axis (x), not others
    m, d = _robot_at(FLOOR, np.array([0.45, 0.0, 0.45]))
    c = AdmittanceController(m)
    c.reset(d)
    c.set_desired_wrench(np.array([0.0, 0.0, 0.0, -0.05, 0.0]))
    c.step(d, 600)  # omega = 0.05 / 3.3 rad/s -> about 9 mrad
    _, q = ee_pose(m, d)
    r = rotation_error(q, DOWN)  # rotation from start to now, world axes
    assert r[0] > 0.005 and r[0] < 0.012 and abs(r[1]) < 0.2 * r[0] and abs(r[2]) < 0.2 * r[0]


def test_admittance_rejects_unstable_euler_and_bad_input() -> None:
    m = load_scene(TABLE, PEG)
    with pytest.raises(ValueError, match="unstable"):
        AdmittanceController(m, discretization="euler")  # seed 003 sec. 5.1 gains at 125 Hz
    AdmittanceController(m, discretization="euler", outer_period=0.001)  # T K_D / M = 0.8: fine
    with pytest.raises(ValueError):
        AdmittanceController(m, outer_period=0.0085)
    c = AdmittanceController(m)
    with pytest.raises(ValueError):
        c.set_desired_wrench(np.zeros(4))
    with pytest.raises(ValueError):
        AdmittanceController(m, mass=-np.ones(6))
    with pytest.raises(ValueError):
        c.frame_rotation = 2.0 * np.eye(3)


def test_admittance_in_a_task_frame() -> None:
    """Action axes = a task frame: task z = world -x, so task f_z = +10 presses +x into the wall."""
    m, d = _robot_at(WALL, np.array([0.58, 0.0, 0.40]))
    rot = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # columns: task axes in world
    c = AdmittanceController(m, frame_rotation=rot)
    c.reset(d)
    c.set_desired_wrench(np.array([0.0, 0.0, 10.0, 0.0, 0.0]))
    c.step(d, 2500)
    w = np.mean([(c.step(d), contact_wrench(m, d))[1] for _ in range(400)], axis=0)
    assert w[0] == pytest.approx(-10.0, abs=1.0)  # world: the wall pushes back along -x
    assert c.last_wrench[2] == pytest.approx(10.0, abs=1.5)


def test_joint_impedance_tracks_offsets() -> None:
    m = load_scene(FLOOR, PEG)
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME)
    c = JointImpedanceController(m, max_offset=0.05)
    c.hold_current(d)
    rng = np.random.default_rng(0)
    for _ in range(5):  # seed 002 eq. 2 actions, one every 0.4 s
        delta = rng.uniform(-0.08, 0.08, 7)
        before = c.q_d.copy()
        target = c.apply_offset(delta)
        assert np.allclose(target - before, np.clip(delta, -0.05, 0.05))
        c.step(d, 400)
    mujoco.mj_forward(m, d)
    c.step(d, 1000)
    assert np.abs(d.qpos[:7] - c.q_d).max() < 2e-3
    # joint limits clip the target
    c.set_target(Q_HOME)
    for _ in range(100):
        c.apply_offset(np.array([0, 0, 0, 0.05, 0, 0, 0]))
    assert c.q_d[3] == pytest.approx(-0.0698)
    with pytest.raises(ValueError):
        c.apply_offset(np.zeros(6))


def test_impedance_bad_inputs() -> None:
    m = load_scene()
    c = CartesianImpedanceController(m)
    with pytest.raises(ValueError):
        c.set_target(np.zeros(2))
    with pytest.raises(ValueError):
        c.set_target(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        c.set_gains((np.ones(5), 1.0))
    with pytest.raises(ValueError):
        c.set_gains((-np.ones(6), 1.0))
    with pytest.raises(ValueError):
        CartesianImpedanceController(m, orientation_log="quarter")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        c.set_feedforward(np.full(6, np.nan))


@pytest.mark.parametrize("period", [1, 10])
def test_null_space_posture_moves_elbow_not_ee(period: int) -> None:
    """The posture term pulls the redundant joint motion toward q_null without disturbing the EE."""
    m = load_scene(FLOOR, PEG)
    d = mujoco.MjData(m)
    pos = np.array([0.45, 0.0, 0.35])
    q_other = solve_ik(m, pos, DOWN, q_init=Q_HOME + np.array([0.6, 0, -0.6, 0, 0, 0, 0])).q
    q_post = solve_ik(m, pos, DOWN, q_init=Q_HOME).q
    set_joint_state(m, d, q_other)
    c = CartesianImpedanceController(m, null_stiffness=20.0, q_null=q_post, null_space_period=period)
    c.set_target(pos, DOWN)
    before = np.linalg.norm(q_other - q_post)
    c.step(d, 3000)
    mujoco.mj_forward(m, d)
    p, q = ee_pose(m, d)
    assert np.linalg.norm(p - pos) < 1e-3 and np.linalg.norm(rotation_error(DOWN, q)) < 2e-3
    assert np.linalg.norm(d.qpos[:7] - q_post) < 0.5 * before


@pytest.mark.slow
def test_long_random_reaching_with_gain_switches_is_stable() -> None:
    """20 s of random reaching targets in the workspace with gains switched every target: no blow-up,
    torques within limits, every target reached to < 1 mm."""
    m = load_scene(FLOOR, PEG)
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME)
    c = CartesianImpedanceController(m)
    rng = np.random.default_rng(7)
    for k in range(10):
        pos = np.array([0.45, 0.0, 0.35]) + rng.uniform([-0.15, -0.2, -0.15], [0.15, 0.2, 0.15])
        ang = rng.uniform(-0.4, 0.4, 3)
        a = float(np.linalg.norm(ang))
        dq = np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * ang / a])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, dq, DOWN)
        c.set_gains(
            ImpedanceGains.approaching() if k % 2 == 0 else ImpedanceGains.assembling(), ramp_steps=50
        )
        c.set_target(pos, quat)
        c.step(d, 2000)
        assert np.all(np.isfinite(d.qpos)) and np.all(np.abs(c.last_tau) <= [87] * 4 + [12] * 3)
        mujoco.mj_forward(m, d)
        assert np.linalg.norm(ee_pose(m, d)[0] - pos) < 1e-3


def test_checked_set_target_equals_validated_set_target_bitwise() -> None:
    """``set_target(..., checked=True)`` (the envs' step, which checked its action) stores the same
    target, feed-forward and kernel flags as the validating path, and so the same torques."""
    m, d = _robot_at(TABLE, np.array([0.45, 0.0, 0.55]))
    rng = np.random.default_rng(3)
    a, b = CartesianImpedanceController(m), CartesianImpedanceController(m)
    for k in range(20):
        pos = np.array([0.45, 0.0, 0.55]) + rng.uniform(-0.05, 0.05, 3)
        quat = DOWN + rng.uniform(-0.1, 0.1, 4)
        quat /= np.linalg.norm(quat)  # unit to rounding, as the env's normalised action
        w = rng.uniform(-5, 5, 6) if k % 3 else np.zeros(6)  # the feed-forward switching on and off
        a.set_target(pos, quat, w)
        b.set_target(pos, quat, w, checked=True)
        for name in ("pos_d", "quat_d", "wrench_ff"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a._flags == b._flags
        assert np.array_equal(a.compute(d), b.compute(d))


def _generic_loop(ctrl, data, n: int, monitor) -> None:
    """The per-step loop the envs ran before ``run`` (``mj_step1`` -> ``ctrl(data)`` -> ``mj_step2``)."""
    for i in range(n):
        mujoco.mj_step1(ctrl.model, data)
        ctrl(data)
        mujoco.mj_step2(ctrl.model, data)
        if monitor is not None and monitor(i):
            return


@pytest.mark.parametrize(
    ("task", "action"),
    [
        ("PCBInsertionEnv", "pose"),
        ("PegInHoleEnv", "force"),
        ("PegInHoleEnv", "pose"),
        ("SnapFitEnv", "joint_delta"),
    ],
)
def test_run_loop_equals_the_per_step_loop_bitwise(task: str, action: str) -> None:
    """``controller.run`` (the env's physics loop, ``compute``'s calls inlined) gives the same bits
    as calling the controller once per step: state, torques, admittance command, monitor stop."""
    import logging

    from lfd_torch.sim import tasks

    logging.disable(logging.WARNING)
    envs = [getattr(tasks, task)(action_mode=action) for _ in range(2)]
    rng = np.random.default_rng(3)
    for e in envs:
        e.reset(seed=1)
        e.action_space.seed(4)
    for k in range(4):
        a = envs[0].action_space.sample() if k % 2 else envs[0].holding_action()
        for e in envs:
            e._apply_action(np.minimum(np.maximum(a, e.action_space.low), e.action_space.high))
        n = int(rng.integers(50, 400))
        stops = []
        for e, fast in zip(envs, (True, False), strict=True):
            mon = e.monitor.after_step
            if fast:
                e.driver.step(n, monitor=mon)
            else:
                _generic_loop(e.driver.active, e.data, n, mon)
            stops.append((e.monitor.physics_steps, e.monitor.failure))
        assert stops[0] == stops[1]
        d0, d1 = envs[0].data, envs[1].data
        for f in ("qpos", "qvel", "ctrl", "qacc_warmstart", "sensordata"):
            assert np.array_equal(getattr(d0, f), getattr(d1, f)), f
        adm = [e.driver.admittance for e in envs]
        if adm[0] is not None:
            for a0, a1 in zip(adm[0].commanded_pose, adm[1].commanded_pose, strict=True):
                assert np.array_equal(a0, a1)
        if stops[0][1] != tasks.FailureReason.NONE:
            break
    logging.disable(logging.NOTSET)


def test_diagonal_gains_in_place_equal_the_gain_matrices() -> None:
    """``set_gains(ImpedanceGains)`` writes the diagonals in place: the law's ``[K, -D]`` and the
    ``stiffness`` / ``damping`` read back are those of ``gains.matrices()``, also right after full
    (non-diagonal) gain matrices and after a ramp."""
    model, _ = _robot_at(FLOOR, np.array([0.4, 0.0, 0.4]))
    c = CartesianImpedanceController(model)
    full = (np.eye(6) * 7.0 + 0.1, np.eye(6) * 2.0 + 0.2)
    for g in (
        ImpedanceGains.at_phase(0.37),
        ImpedanceGains(1.0, 2.0, 3.0, 4.0),
        ImpedanceGains.approaching(),
    ):
        for before in ("full", "ramp"):
            c.set_gains(full)
            if before == "ramp":
                c.set_gains(ImpedanceGains.assembling(), ramp_steps=2)
                c._advance_ramp()
                c._advance_ramp()
            c.set_gains(g)
            k, d = g.matrices()
            assert np.array_equal(c._KD, np.concatenate([k, -d], axis=1))
            assert np.array_equal(c.stiffness, k) and np.array_equal(c.damping, d)
