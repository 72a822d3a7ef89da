"""The Panda model: structure, limits, gravity compensation, IK, the wrench convention, rendering."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lfd_torch.sim.robot import (
    ACTUATOR_NAMES,
    EE_SITE,
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    Q_HOME,
    TORQUE_LIMITS,
    PandaHandles,
    build_scene_xml,
    contact_wrench,
    contact_wrench_from_contacts,
    ee_pose,
    load_scene,
    set_joint_state,
    solve_ik,
    world_to_frame,
)

TABLE = (
    '<geom name="floor" type="plane" size="2 2 0.1"/>'
    '<geom name="table" type="box" pos="0.45 0 0.2" size="0.15 0.15 0.2"/>'
)
PEG = '<geom name="peg" type="cylinder" size="0.01 0.03" pos="0 0 0.03" density="7800"/>'
DOWN = np.array([0.0, 1.0, 0.0, 0.0])


def test_structure_and_limits() -> None:
    m = load_scene(TABLE, PEG)
    h = PandaHandles.from_model(m)
    assert m.opt.timestep == pytest.approx(0.001)
    for i, (j, a) in enumerate(zip(JOINT_NAMES, ACTUATOR_NAMES, strict=True)):
        jid = m.joint(j).id
        assert m.jnt_limited[jid] and np.allclose(m.jnt_range[jid], [JOINT_LOWER[i], JOINT_UPPER[i]])
        act = m.actuator(a)
        assert act.trntype == mujoco.mjtTrn.mjTRN_JOINT and act.gear[0] == 1.0
        assert np.allclose(act.ctrlrange, [-TORQUE_LIMITS[i], TORQUE_LIMITS[i]])
        assert m.dof_damping[m.jnt_dofadr[jid]] > 0 and m.dof_armature[m.jnt_dofadr[jid]] > 0
    assert np.allclose(TORQUE_LIMITS, [87, 87, 87, 87, 12, 12, 12])
    # Franka's published total arm mass is about 18 kg (links 1-7 + base in Gaz et al.: 17.7 kg)
    assert 15.0 < sum(m.body_mass[m.body(f"panda_link{i}").id] for i in range(8)) < 20.0
    assert h.contiguous_dofs
    # the held part uses MuJoCo's defaults (not the robot's class) and gets its mass from its density
    peg = m.geom("peg")
    assert peg.friction[0] == pytest.approx(1.0)
    assert m.body("held_part").mass[0] == pytest.approx(7800 * math.pi * 0.01**2 * 0.06, rel=1e-6)


def test_home_pose_and_dh_reach() -> None:
    m = load_scene()
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME)
    p, q = ee_pose(m, d)
    assert np.allclose(p, [0.30689, 0.0, 0.49028], atol=1e-4)
    assert abs(abs(q @ DOWN) - 1.0) < 1e-9
    # zero configuration: the arm stands straight up, flange at 0.333+0.316+0.384-0.107 and x = 0.088
    set_joint_state(m, d, np.clip(np.zeros(7), JOINT_LOWER, JOINT_UPPER))
    d.qpos[:7] = 0.0
    mujoco.mj_kinematics(m, d)
    flange = d.site("ft_site").xpos
    assert np.allclose(flange, [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-9)


def test_gravity_compensation_holds_still() -> None:
    m = load_scene(TABLE, PEG)
    d = mujoco.MjData(m)
    q0 = Q_HOME + np.array([0.3, 0.2, -0.2, 0.3, 0.4, -0.3, 0.5])
    set_joint_state(m, d, q0)
    for _ in range(2000):
        mujoco.mj_step1(m, d)
        d.ctrl[:] = d.qfrc_bias[:7]
        mujoco.mj_step2(m, d)
    assert np.abs(d.qpos[:7] - q0).max() < 1e-6


def test_handles_with_free_body_first() -> None:
    xml = build_scene_xml(
        '<body name="box" pos="1 1 0.5"><freejoint/><geom type="box" size="0.02 0.02 0.02"/></body>'
    )
    # put the free body before the robot in the tree: build it by hand from the generated XML
    xml = xml.replace(
        "<worldbody>\n",
        '<worldbody>\n<body name="box0" pos="1 0 0.5"><freejoint/>'
        '<geom type="box" size="0.02 0.02 0.02"/></body>\n',
        1,
    )
    m = mujoco.MjModel.from_xml_string(xml)
    h = PandaHandles.from_model(m)
    assert h.qpos_adr[0] == 7 and h.dof_adr[0] == 6
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME, handles=h)
    assert np.allclose(h.q(d), Q_HOME)


def test_bad_inputs_raise() -> None:
    m = load_scene()
    d = mujoco.MjData(m)
    with pytest.raises(ValueError):
        set_joint_state(m, d, np.zeros(6))
    with pytest.raises(ValueError):
        set_joint_state(m, d, np.full(7, 10.0))
    with pytest.raises(ValueError):
        solve_ik(m, np.zeros(2), DOWN)
    with pytest.raises(ValueError):
        PandaHandles.from_model(mujoco.MjModel.from_xml_string("<mujoco/>"))
    with pytest.raises(ValueError, match="MuJoCo could not compile"):
        load_scene("<geom type='nonsense'/>")


def test_ik_reaches_sampled_poses() -> None:
    m = load_scene()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(10):
        pos = np.array([0.45, 0.0, 0.3]) + rng.uniform(-0.15, 0.15, 3)
        ang = rng.uniform(-0.3, 0.3, 3)
        a = float(np.linalg.norm(ang))
        dq = np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * ang / a])
        quat = _qmul(dq, DOWN)
        res = solve_ik(m, pos, quat)
        assert res.success, res
        assert np.all(res.q >= JOINT_LOWER) and np.all(res.q <= JOINT_UPPER)
        set_joint_state(m, d, res.q)
        p, q = ee_pose(m, d)
        assert np.linalg.norm(p - pos) < 1e-5 and abs(abs(q @ quat) - 1) < 1e-8


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def test_wrench_convention_free_and_pressing() -> None:
    """No contact -> ~0 (weight removed); pressing down on a table -> f_z > 0, matches contacts."""
    m = load_scene(TABLE, PEG)
    d = mujoco.MjData(m)
    h = PandaHandles.from_model(m)
    res = solve_ik(m, np.array([0.45, 0.0, 0.45]), DOWN)
    set_joint_state(m, d, res.q)
    for _ in range(50):  # static hold in the air
        mujoco.mj_step1(m, d)
        d.ctrl[:] = d.qfrc_bias[:7]
        mujoco.mj_step2(m, d)
    assert np.abs(contact_wrench(m, d, h)).max() < 0.05
    # now touch the table (top z = 0.4, peg length 0.06) and push down with 20 N via J^T f
    res = solve_ik(m, np.array([0.45, 0.0, 0.4605]), DOWN)
    set_joint_state(m, d, res.q)
    jac = np.zeros((6, m.nv))
    for _ in range(800):
        mujoco.mj_step1(m, d)
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], h.ee_site_id)
        d.ctrl[:] = d.qfrc_bias[:7] + jac[:3].T @ np.array([0.0, 0.0, -20.0]) - 5.0 * d.qvel[:7]
        mujoco.mj_step2(m, d)
    mujoco.mj_forward(m, d)
    w = contact_wrench(m, d, h)
    w_exact = contact_wrench_from_contacts(m, d, h)
    assert w[2] == pytest.approx(20.0, abs=0.5)
    assert np.abs(w - w_exact).max() < 0.05
    # expressed in the EE frame (z down) the push reads -20 N
    w_ee = world_to_frame(w, d.site(EE_SITE).xmat.reshape(3, 3))
    assert w_ee[2] == pytest.approx(-20.0, abs=0.5)


def test_render_png(tmp_path: object) -> None:
    from pathlib import Path

    from lfd_torch.sim.render import render_png

    m = load_scene('<light pos="0 0 2"/>' + TABLE, PEG)
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME)
    out = Path(str(tmp_path)) / "panda.png"
    img = render_png(m, d, out, width=160, height=120)
    assert img.shape == (120, 160, 3) and img.std() > 5
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_rollout_png_sequence(tmp_path: object) -> None:
    from pathlib import Path

    from lfd_torch.sim.render import render_rollout

    m = load_scene('<light pos="0 0 2"/>' + TABLE, PEG)
    d = mujoco.MjData(m)
    set_joint_state(m, d, Q_HOME)

    def advance(data: mujoco.MjData) -> None:
        for _ in range(20):
            data.ctrl[:] = data.qfrc_bias[:7] + 2.0
            mujoco.mj_step(m, data)

    out = Path(str(tmp_path)) / "roll"
    frames = render_rollout(m, d, advance, 3, out, width=96, height=72)
    assert len(frames) == 3 and not np.array_equal(frames[0], frames[2])
    assert sorted(p.name for p in out.parent.glob("roll_*.png")) == [
        "roll_0000.png",
        "roll_0001.png",
        "roll_0002.png",
    ]
