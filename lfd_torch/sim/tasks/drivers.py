"""What moves the held part: the torque-controlled Panda, or a robot-free floating carrier.

Both drivers expose the same small interface to the task envs and demonstrators:
``reset(pos, quat)``, ``set_target(pos, quat, wrench_ff)``, ``set_gains(gains)``, ``step(n)``
(``n`` physics steps of 1 ms with the Cartesian impedance closing the loop at every step),
``ee_pose()``, ``ee_velocity()``, ``wrench()`` (project convention, see
:mod:`lfd_torch.sim.robot.wrench`: environment on part, world axes, moment about ``ee_site``) and
joint readings (zeros for the floating carrier).

* :class:`PandaDriver` -- the Panda of :mod:`lfd_torch.sim.robot` with
  :class:`~lfd_torch.sim.controllers.cartesian_impedance.CartesianImpedanceController` (seed 000
  eq. 10) and, for joint-offset actions, a joint-space impedance.
* :class:`FloatingDriver` -- the held part on a free body with robot-like inertia; the same
  impedance law is applied as a wrench through ``xfrc_applied`` (no Jacobian, no arm dynamics);
  used by the contact-realism tests, which must not depend on the arm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import rotation_error
from lfd_torch.sim.controllers.admittance import AdmittanceController
from lfd_torch.sim.controllers.cartesian_impedance import CartesianImpedanceController, ImpedanceGains
from lfd_torch.sim.controllers.joint_impedance import JointImpedanceController
from lfd_torch.sim.robot.handles import PandaHandles, set_joint_state
from lfd_torch.sim.robot.ik import solve_ik
from lfd_torch.sim.robot.panda import Q_HOME, build_scene_xml
from lfd_torch.sim.robot.wrench import FTReader, contact_wrench_on_geoms
from lfd_torch.sim.tasks.scenes import SceneSpec, floating_scene_xml

__all__ = ["Driver", "PandaDriver", "FloatingDriver", "ImpedanceGains", "make_driver"]


def _body_mask_below(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Boolean (nbody,) mask of ``root`` and all its descendants."""
    mask = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        j = b
        while j > 0 and j != root:
            j = int(model.body_parentid[j])
        mask[b] = j == root
    return mask


class Driver:
    """Common state of both drivers (see the module docstring for the interface)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    #: geom ids of the held part (contacts of these with fixture features may be expected)
    part_geoms: np.ndarray
    #: geom ids of the robot (links, sensor, tool): any contact with the world is unexpected
    robot_geoms: np.ndarray
    has_joints: bool = False

    def __init__(self) -> None:
        self.ee_site = -1
        self._quat = np.zeros(4)

    # -- readings -------------------------------------------------------------------------------
    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """EE site position (3,) and unit quaternion (w, x, y, z) with w >= 0 (copies)."""
        mujoco.mju_mat2Quat(self._quat, self.data.site_xmat[self.ee_site])
        q = self._quat.copy()
        if q[0] < 0:
            q = -q
        return self.data.site_xpos[self.ee_site].copy(), q

    def state_into(self, out: np.ndarray) -> np.ndarray:
        """``[ee_pos (3), ee_quat (4), ee_twist (6), wrench (6), q (7), qd (7)]`` into ``out`` (33,)
        (the env's default observation: the readers below, without temporaries); returns ``out``."""
        p, q = self.ee_pose()
        out[0:3], out[3:7] = p, q
        out[7:13] = self.ee_velocity()
        out[13:19] = self.wrench()
        out[19:26] = self.joint_positions()
        out[26:33] = self.joint_velocities()
        return out

    def joint_positions(self) -> np.ndarray:
        """Joint angles (7,) [rad] (zeros without a robot)."""
        return np.zeros(7)

    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (7,) [rad/s] (zeros without a robot)."""
        return np.zeros(7)

    def joint_torques(self) -> np.ndarray:
        """Commanded joint torques (7,) [Nm] (zeros without a robot)."""
        return np.zeros(7)


class PandaDriver(Driver):
    """The Panda with the project's Cartesian impedance controller (and a joint impedance mode).

    :param spec: the task scene.
    :param gains: initial Cartesian impedance gains (default seed 000 approaching).
    """

    has_joints = True

    def __init__(self, spec: SceneSpec, gains: ImpedanceGains | None = None) -> None:
        super().__init__()
        xml = build_scene_xml(
            spec.worldbody_xml,
            spec.held_part_xml,
            option_xml=spec.option_xml(),
            default_xml=spec.default_xml(),
            contact_xml=spec.contact_xml,
            extra_xml=spec.extra_xml,
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.handles = PandaHandles.from_model(self.model)
        self.ee_site = self.handles.ee_site_id
        self.controller = CartesianImpedanceController(
            self.model, gains or ImpedanceGains.approaching(), handles=self.handles
        )
        self._ik_data = mujoco.MjData(self.model)
        held = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "held_part")
        link0 = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "panda_link0")
        part_mask = _body_mask_below(self.model, held)
        robot_mask = _body_mask_below(self.model, link0) & ~part_mask
        gb = self.model.geom_bodyid
        self.part_geoms = np.flatnonzero(part_mask[gb])
        self.robot_geoms = np.flatnonzero(robot_mask[gb])
        self.joint_controller = JointImpedanceController(self.model, handles=self.handles)
        self.admittance: AdmittanceController | None = None
        self.active: object = self.controller
        self.mode = "cartesian"
        h = self.handles
        # the robot's entries as slices where they are consecutive (views, no fancy-index copies)
        self._dsl, self._qsl, self._asl = (
            slice(int(a[0]), int(a[0]) + len(a)) if np.all(np.diff(a) == 1) else a
            for a in (h.dof_adr, h.qpos_adr, h.actuator_ids)
        )
        self.q_init = Q_HOME.copy()
        self._ft = FTReader(self.model, self.data, self.handles)

    @property
    def ft_reader(self) -> FTReader:
        """The F/T reader of :meth:`wrench` (its views feed the monitor's compiled checks)."""
        return self._ft

    def reset(
        self, pos: np.ndarray, quat: np.ndarray, q_init: np.ndarray | None = None, seed: int = 0
    ) -> bool:
        """Place the EE at a pose by IK (robot at rest) and hold it; returns whether IK converged."""
        mujoco.mj_resetData(self.model, self.data)
        res = solve_ik(
            self.model,
            pos,
            quat,
            self.q_init if q_init is None else q_init,
            data=self._ik_data,
            seed=seed,
            pos_tol=2e-5,
            rot_tol=2e-4,
        )
        set_joint_state(self.model, self.data, res.q, handles=self.handles)
        self.controller.set_target(np.asarray(pos, float), np.asarray(quat, float), np.zeros(6))
        self.controller.q_null = res.q.copy()
        self.joint_controller.set_target(res.q)
        self.active, self.mode = self.controller, "cartesian"
        # hold torques in place before the first step, so the t = 0 readings (F/T) are consistent
        self.controller(self.data)
        mujoco.mj_forward(self.model, self.data)
        return bool(res.success)

    def set_target(
        self,
        pos: np.ndarray,
        quat: np.ndarray | None = None,
        wrench_ff: np.ndarray | None = None,
        *,
        checked: bool = False,
    ) -> None:
        """Cartesian impedance target (EE site, world) and feed-forward wrench (project convention).

        :param checked: the caller has checked the arrays (see
            :meth:`CartesianImpedanceController.set_target`)."""
        self.active, self.mode = self.controller, "cartesian"
        self.controller.set_target(pos, quat, wrench_ff, checked=checked)

    def set_gains(self, gains: ImpedanceGains, ramp_steps: int = 0) -> None:
        """Switch the Cartesian impedance gains online."""
        self.controller.set_gains(gains, ramp_steps)

    def set_joint_target(self, q: np.ndarray) -> None:
        """Switch to joint impedance around ``q`` (7,) [rad] (clipped to the joint limits)."""
        if self.mode != "joint":
            self.joint_controller.hold_current(self.data)
        self.active, self.mode = self.joint_controller, "joint"
        self.joint_controller.set_target(q)

    def apply_joint_offset(self, delta: np.ndarray) -> np.ndarray:
        """Seed 002 eq. 2: add joint increments (7,) to the joint-impedance target; returns it."""
        if self.mode != "joint":
            self.joint_controller.hold_current(self.data)
            self.active, self.mode = self.joint_controller, "joint"
        return self.joint_controller.apply_offset(delta, self.data)

    def set_desired_wrench(self, wrench: np.ndarray, frame_rotation: np.ndarray | None = None) -> None:
        """Switch to admittance control (seed 003 eq. 1-3, 125 Hz over the 1 kHz impedance).

        :param wrench: desired 5-D ``[fx, fy, fz, mx, my]`` in the project convention (environment on
            part) and the axes of ``frame_rotation`` (world-from-task, default world).
        """
        if self.admittance is None:
            self.admittance = AdmittanceController(
                self.model, frame_rotation=frame_rotation, handles=self.handles
            )
        elif frame_rotation is not None:
            self.admittance.frame_rotation = np.asarray(frame_rotation, float)
        if self.mode != "admittance":
            self.admittance.reset(self.data)
            self.active, self.mode = self.admittance, "admittance"
        self.admittance.set_desired_wrench(wrench)

    def step(self, n: int = 1, monitor: object | None = None) -> None:
        """``n`` physics steps, controller at every step; stop early when ``monitor(i)`` is true."""
        self.active.run(self.data, n, monitor)  # type: ignore[attr-defined]

    def ee_velocity(self) -> np.ndarray:
        """EE twist [v; w] (6,), world axes."""
        jac = self.controller.jacobian(self.data)
        return jac @ self.data.qvel[self._dsl]

    def state_into(self, out: np.ndarray) -> np.ndarray:
        d, sid = self.data, self.ee_site
        out[0:3] = d.site_xpos[sid]
        q = out[3:7]
        mujoco.mju_mat2Quat(q, d.site_xmat[sid])
        if q[0] < 0:
            q *= -1.0
        qv = d.qvel[self._dsl]
        np.dot(self.controller.jacobian(d), qv, out=out[7:13])
        self._ft.read(out[13:19])
        out[19:26] = d.qpos[self._qsl]
        out[26:33] = qv
        return out

    def wrench(self) -> np.ndarray:
        """F/T reading in the project convention (environment on part, world axes, about ee_site)."""
        return self._ft.read()

    def wrench_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`wrench` into ``out`` (6,) (the monitor's per-step reading); returns ``out``."""
        return self._ft.read(out)

    def control_state(self) -> dict:
        """Copy of the controllers' targets and gains (see :meth:`AssemblyEnv.snapshot`)."""
        c = self.controller
        st = {
            "mode": self.mode,
            "pos_d": None if c.pos_d is None else c.pos_d.copy(),
            "quat_d": None if c.quat_d is None else c.quat_d.copy(),
            "wrench_ff": c.wrench_ff.copy(),
            "K": c.stiffness,
            "D": c.damping,
            "q_d": None if self.joint_controller.q_d is None else self.joint_controller.q_d.copy(),
        }
        return st

    def set_control_state(self, st: dict) -> None:
        """Restore :meth:`control_state` (Cartesian or joint mode; admittance restarts from the pose)."""
        c = self.controller
        c.pos_d = None if st["pos_d"] is None else st["pos_d"].copy()
        c.quat_d = None if st["quat_d"] is None else st["quat_d"].copy()
        c.set_feedforward(st["wrench_ff"])
        c.set_gains((st["K"], st["D"]))
        if st["q_d"] is not None:
            self.joint_controller.set_target(st["q_d"])
        self.active, self.mode = (
            (self.joint_controller, "joint") if st["mode"] == "joint" else (c, "cartesian")
        )

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qsl].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dsl].copy()

    def joint_torques(self) -> np.ndarray:
        return self.data.ctrl[self._asl].copy()


class FloatingDriver(Driver):
    """Held part on a free carrier body driven by a Cartesian impedance wrench (no robot).

    ``f = K_p (p_d - p) - D_p v - w_ff,f + m g_comp``, ``tau = K_o log(q_d q^-1) - D_o w - w_ff,m``
    applied at the EE site through ``xfrc_applied`` (moments shifted to the carrier's centre of mass).
    The wrench reading is the exact contact wrench summed from the contact list (project convention).

    :param carrier_mass: carrier mass [kg]; :param carrier_inertia: carrier inertia [kg m^2] (both
        stand in for the arm's reflected inertia and keep the stiff impedance stable at 1 kHz).
    """

    def __init__(
        self,
        spec: SceneSpec,
        gains: ImpedanceGains | None = None,
        *,
        carrier_mass: float = 1.5,
        carrier_inertia: float = 0.02,
    ) -> None:
        super().__init__()
        self.spec = spec
        xml = floating_scene_xml(
            spec,
            spec.fixture_pos + np.array([0, 0, 0.2]),
            np.array([0.0, 1.0, 0.0, 0.0]),
            carrier_mass=carrier_mass,
            carrier_inertia=carrier_inertia,
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "held_part")
        self.ee_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "ee_site")
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "carrier")
        self._qadr = int(self.model.jnt_qposadr[jid])
        self._dadr = int(self.model.jnt_dofadr[jid])
        mask = _body_mask_below(self.model, self.body)
        self.part_geoms = np.flatnonzero(mask[self.model.geom_bodyid])
        self._part_geom_mask = mask[self.model.geom_bodyid]
        self.robot_geoms = np.zeros(0, dtype=np.int64)
        self.mass = float(self.model.body_subtreemass[self.body])
        self.gains = gains or ImpedanceGains.approaching()
        self.pos_d = np.zeros(3)
        self.quat_d = np.array([0.0, 1.0, 0.0, 0.0])
        self.wrench_ff = np.zeros(6)

    def reset(
        self, pos: np.ndarray, quat: np.ndarray, q_init: np.ndarray | None = None, seed: int = 0
    ) -> bool:
        """Place the carrier (its origin is the EE site) at a pose, at rest."""
        mujoco.mj_resetData(self.model, self.data)
        q = np.asarray(quat, float)
        self.data.qpos[self._qadr : self._qadr + 3] = pos
        self.data.qpos[self._qadr + 3 : self._qadr + 7] = q / np.linalg.norm(q)
        mujoco.mj_forward(self.model, self.data)
        self.set_target(pos, quat, np.zeros(6))
        return True

    def set_target(
        self,
        pos: np.ndarray,
        quat: np.ndarray | None = None,
        wrench_ff: np.ndarray | None = None,
        *,
        checked: bool = False,
    ) -> None:
        """The impedance target; ``checked`` is accepted for the Panda driver's interface (this
        driver does not check its arrays)."""
        self.pos_d = np.asarray(pos, float).copy()
        if quat is not None:
            q = np.asarray(quat, float)
            self.quat_d = q / np.linalg.norm(q)
        if wrench_ff is not None:
            self.wrench_ff = np.asarray(wrench_ff, float).copy()

    def set_gains(self, gains: ImpedanceGains, ramp_steps: int = 0) -> None:
        self.gains = gains

    def control_state(self) -> dict:
        return {
            "pos_d": self.pos_d.copy(),
            "quat_d": self.quat_d.copy(),
            "wrench_ff": self.wrench_ff.copy(),
            "gains": self.gains,
        }

    def set_control_state(self, st: dict) -> None:
        self.pos_d, self.quat_d = st["pos_d"].copy(), st["quat_d"].copy()
        self.wrench_ff, self.gains = st["wrench_ff"].copy(), st["gains"]

    def set_joint_target(self, q: np.ndarray) -> None:
        raise ValueError("the floating carrier has no joints: use a Cartesian action mode")

    def apply_joint_offset(self, delta: np.ndarray) -> np.ndarray:
        raise ValueError("the floating carrier has no joints: use a Cartesian action mode")

    def set_desired_wrench(self, wrench: np.ndarray, frame_rotation: np.ndarray | None = None) -> None:
        raise ValueError("admittance control needs the Panda driver (robot='panda')")

    def _apply(self) -> None:
        d, g = self.data, self.gains
        p = d.site_xpos[self.ee_site]
        v = d.qvel[self._dadr : self._dadr + 3]
        # free-joint angular velocity is in the body frame: rotate it into world axes
        w = d.xmat[self.body].reshape(3, 3) @ d.qvel[self._dadr + 3 : self._dadr + 6]
        mujoco.mju_mat2Quat(self._quat, d.site_xmat[self.ee_site])
        f = g.k_pos * (self.pos_d - p) - g.d_pos * v - self.wrench_ff[:3]
        f[2] += self.mass * 9.81
        t = g.k_ori * rotation_error(self.quat_d, self._quat) - g.d_ori * w - self.wrench_ff[3:]
        com = d.xipos[self.body]
        # xfrc_applied acts at the centre of mass: move the moment from the EE site to the com
        d.xfrc_applied[self.body, :3] = f
        d.xfrc_applied[self.body, 3:] = t + np.cross(p - com, f)

    def step(self, n: int = 1, monitor: object | None = None) -> None:
        m, d = self.model, self.data
        for i in range(n):
            self._apply()
            mujoco.mj_step(m, d)
            if monitor is not None and monitor(i):  # type: ignore[operator]
                return
        # keep kinematics in sync with the state for readers
        mujoco.mj_kinematics(m, d)

    def ee_velocity(self) -> np.ndarray:
        # free joint: linear velocity of the body origin (= EE site) in world axes, angular in body axes
        d = self.data
        w = d.xmat[self.body].reshape(3, 3) @ d.qvel[self._dadr + 3 : self._dadr + 6]
        return np.concatenate([d.qvel[self._dadr : self._dadr + 3], w])

    def wrench(self) -> np.ndarray:
        """Exact contact wrench on the held part (environment on part, world, about the EE site)."""
        return contact_wrench_on_geoms(
            self.model, self.data, self._part_geom_mask, self.data.site_xpos[self.ee_site]
        )

    def wrench_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`wrench` into ``out`` (6,); returns ``out``."""
        out[:] = self.wrench()
        return out


def make_driver(robot: str, spec: SceneSpec, gains: ImpedanceGains | None = None) -> Driver:
    """``"panda"`` -> :class:`PandaDriver`, ``"floating"`` -> :class:`FloatingDriver`."""
    if robot == "panda":
        return PandaDriver(spec, gains)
    if robot == "floating":
        return FloatingDriver(spec, gains)
    raise ValueError(f"robot must be 'panda' or 'floating', got {robot!r}")
