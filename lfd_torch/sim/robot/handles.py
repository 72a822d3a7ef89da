"""Index lookups into a compiled Panda scene, state setters and end-effector readers (numpy, MuJoCo)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import as_vector
from lfd_torch.sim.robot.panda import (
    ACTUATOR_NAMES,
    EE_SITE,
    FT_BODY,
    FT_FORCE_SENSOR,
    FT_SITE,
    FT_TORQUE_SENSOR,
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    TORQUE_LIMITS,
)

__all__ = ["PandaHandles", "set_joint_state", "ee_pose", "ee_velocity"]


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ValueError(
            f"{obj.name[6:].lower()} {name!r} not found in the model: build the scene with "
            "lfd_torch.sim.robot.build_scene_xml"
        )
    return int(i)


@dataclass(frozen=True)
class PandaHandles:
    """Addresses of the Panda's joints, actuators, sites and F/T sensor in one compiled model.

    Build once per model with :meth:`from_model`; tasks may add free bodies, so the robot's
    ``qpos`` / ``qvel`` entries are not assumed to come first.

    :ivar qpos_adr: int array (7,), ``data.qpos[qpos_adr]`` are the joint angles.
    :ivar dof_adr: int array (7,), ``data.qvel[dof_adr]`` / ``qfrc_bias[dof_adr]`` / Jacobian columns.
    :ivar actuator_ids: int array (7,), ``data.ctrl[actuator_ids]`` are the joint torques [Nm].
    :ivar ee_site_id: id of :data:`EE_SITE`; ft_site_id: id of :data:`FT_SITE`.
    :ivar ft_body_id: id of the sensor body (the subtree whose weight is removed from F/T readings).
    :ivar force_adr / torque_adr: ``sensordata`` start of the 3-D force / torque sensor.
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    ee_site_id: int
    ft_site_id: int
    ft_body_id: int
    force_adr: int
    torque_adr: int
    contiguous_dofs: bool

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> PandaHandles:
        """Look up every Panda name in ``model``; raises ``ValueError`` naming what is missing."""
        jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        qpos_adr = np.array([model.jnt_qposadr[j] for j in jids], dtype=np.int64)
        dof_adr = np.array([model.jnt_dofadr[j] for j in jids], dtype=np.int64)
        act = np.array([_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATOR_NAMES], dtype=np.int64)
        fs = _id(model, mujoco.mjtObj.mjOBJ_SENSOR, FT_FORCE_SENSOR)
        ts = _id(model, mujoco.mjtObj.mjOBJ_SENSOR, FT_TORQUE_SENSOR)
        contiguous = bool(np.all(np.diff(dof_adr) == 1)) and bool(np.all(np.diff(act) == 1))
        return cls(
            qpos_adr=qpos_adr,
            dof_adr=dof_adr,
            actuator_ids=act,
            ee_site_id=_id(model, mujoco.mjtObj.mjOBJ_SITE, EE_SITE),
            ft_site_id=_id(model, mujoco.mjtObj.mjOBJ_SITE, FT_SITE),
            ft_body_id=_id(model, mujoco.mjtObj.mjOBJ_BODY, FT_BODY),
            force_adr=int(model.sensor_adr[fs]),
            torque_adr=int(model.sensor_adr[ts]),
            contiguous_dofs=contiguous,
        )

    @property
    def joint_lower(self) -> np.ndarray:
        """Franka joint lower limits [rad], shape (7,)."""
        return JOINT_LOWER.copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """Franka joint upper limits [rad], shape (7,)."""
        return JOINT_UPPER.copy()

    @property
    def torque_limits(self) -> np.ndarray:
        """Franka joint torque limits [Nm], shape (7,)."""
        return TORQUE_LIMITS.copy()

    def q(self, data: mujoco.MjData) -> np.ndarray:
        """Joint angles [rad], shape (7,) (a copy)."""
        return data.qpos[self.qpos_adr].copy()

    def qd(self, data: mujoco.MjData) -> np.ndarray:
        """Joint velocities [rad/s], shape (7,) (a copy)."""
        return data.qvel[self.dof_adr].copy()

    def tau(self, data: mujoco.MjData) -> np.ndarray:
        """Commanded joint torques ``data.ctrl`` [Nm], shape (7,) (a copy)."""
        return data.ctrl[self.actuator_ids].copy()


def set_joint_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    q: np.ndarray,
    qd: np.ndarray | None = None,
    handles: PandaHandles | None = None,
    forward: bool = True,
) -> None:
    """Write the Panda's joint angles (and velocities, default zero) and run ``mj_forward``.

    :param q: joint angles [rad], shape (7,); must lie inside the Franka joint limits.
    :param qd: joint velocities [rad/s], shape (7,) or None for zeros.
    :raises ValueError: on a wrong shape, non-finite values or angles outside the limits.
    """
    h = handles or PandaHandles.from_model(model)
    q = as_vector(q, 7, "q")
    if np.any(q < JOINT_LOWER - 1e-9) or np.any(q > JOINT_UPPER + 1e-9):
        raise ValueError(f"q outside the Franka joint limits: {q}")
    data.qpos[h.qpos_adr] = q
    if qd is None:
        data.qvel[h.dof_adr] = 0.0
    else:
        qd = np.asarray(qd, dtype=np.float64)
        if qd.shape != (7,):
            raise ValueError(f"qd must have shape (7,), got {qd.shape}")
        data.qvel[h.dof_adr] = qd
    if forward:
        mujoco.mj_forward(model, data)


def ee_pose(
    model: mujoco.MjModel, data: mujoco.MjData, handles: PandaHandles | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """End-effector site pose from the last ``mj_forward`` / ``mj_kinematics``.

    :returns: position [m] shape (3,), unit quaternion (w, x, y, z) shape (4,) with w >= 0, world frame.
    """
    h = handles or PandaHandles.from_model(model)
    pos = data.site_xpos[h.ee_site_id].copy()
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[h.ee_site_id])
    if quat[0] < 0:
        quat = -quat
    return pos, quat


def ee_velocity(
    model: mujoco.MjModel, data: mujoco.MjData, handles: PandaHandles | None = None
) -> np.ndarray:
    """End-effector site twist ``[v; w]`` in world axes [m/s, rad/s], shape (6,) (from ``mj_jacSite``)."""
    h = handles or PandaHandles.from_model(model)
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], h.ee_site_id)
    return jac @ data.qvel
