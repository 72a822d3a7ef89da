"""Shared pieces of the torque controllers: robot addresses, torque output, quaternion helpers."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import mujoco
import numpy as np

from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import TORQUE_LIMITS

__all__ = ["DataViews", "TorqueController", "quat_log_error", "quat_mul", "quat_exp_rotvec", "as_gain_matrix"]


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of (w, x, y, z) quaternions, shape (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_exp_rotvec(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation vector ``r`` (axis * full angle), shape (4,)."""
    angle = math.sqrt(float(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]])
    s = math.sin(0.5 * angle) / angle
    return np.array([math.cos(0.5 * angle), s * r[0], s * r[1], s * r[2]])


def quat_log_error(qd: np.ndarray, q: np.ndarray, full_angle: bool = True) -> np.ndarray:
    """Orientation error ``log(q_d * conj(q))`` in world axes, shortest path, shape (3,).

    The sign of ``q_d`` is flipped when ``q_d . q < 0`` (double cover) before the log.

    :param full_angle: True -> rotation vector ``axis * theta`` (= 2 x seed 000 eq. 5's log), so a
        rotational stiffness acts on the full angle [Nm/rad]; False -> seed 000 eq. 5's half-angle
        log ``arccos(w) u / |u| = axis * theta / 2``.
    """
    qw, qx, qy, qz = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    dw, dx, dy, dz = float(qd[0]), float(qd[1]), float(qd[2]), float(qd[3])
    if dw * qw + dx * qx + dy * qy + dz * qz < 0.0:
        dw, dx, dy, dz = -dw, -dx, -dy, -dz
    # e = q_d * conj(q)
    ew = dw * qw + dx * qx + dy * qy + dz * qz
    ex = -dw * qx + dx * qw - dy * qz + dz * qy
    ey = -dw * qy + dx * qz + dy * qw - dz * qx
    ez = -dw * qz - dx * qy + dy * qx + dz * qw
    n = math.sqrt(ex * ex + ey * ey + ez * ez)
    scale = 2.0 if full_angle else 1.0
    if n < 1e-12:
        return np.array([scale * ex, scale * ey, scale * ez])
    s = scale * math.atan2(n, ew) / n
    return np.array([s * ex, s * ey, s * ez])


def as_gain_matrix(gain: float | np.ndarray, dim: int, name: str) -> np.ndarray:
    """A positive semi-definite (dim, dim) gain matrix from a scalar, a diagonal (dim,) or a matrix."""
    g = np.asarray(gain, dtype=np.float64)
    if g.ndim == 0:
        g = np.full(dim, float(g))
    if g.shape == (dim,):
        g = np.diag(g)
    if g.shape != (dim, dim):
        raise ValueError(f"{name} must be a scalar, ({dim},) or ({dim}, {dim}); got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ValueError(f"{name} must be finite")
    if np.linalg.eigvalsh(0.5 * (g + g.T)).min() < -1e-9:
        raise ValueError(f"{name} must be positive semi-definite")
    return g


@dataclass
class DataViews:
    """Numpy arrays of one ``MjData`` at the Panda's entries (views when the robot's entries are
    contiguous; ``ctrl`` is None when they are not and must then be written by index)."""

    qpos: np.ndarray
    qvel: np.ndarray
    bias: np.ndarray
    ctrl: np.ndarray | None
    site_xpos: np.ndarray
    site_xmat: np.ndarray


class TorqueController(ABC):
    """Base of the joint-torque controllers: caches addresses, compensation and the torque output.

    :param model: a compiled Panda scene (:func:`lfd_torch.sim.robot.build_scene_xml`).
    :param gravity_compensation: add ``data.qfrc_bias`` (gravity + Coriolis/centrifugal, the ``h(.)``
        of seed 000 eq. 10) at the robot dofs.
    :param clip_torque: clip the output to Franka's torque limits (87 / 12 Nm).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        gravity_compensation: bool = True,
        clip_torque: bool = True,
        handles: PandaHandles | None = None,
    ) -> None:
        self.model = model
        self.handles = handles or PandaHandles.from_model(model)
        self.gravity_compensation = bool(gravity_compensation)
        self.clip_torque = bool(clip_torque)
        self._dof = self.handles.dof_adr
        self._qadr = self.handles.qpos_adr
        self._act = self.handles.actuator_ids
        h = self.handles
        # Fast contiguous slices where the robot's dofs / actuators are consecutive (the usual case).
        if h.contiguous_dofs and np.all(np.diff(h.qpos_adr) == 1):
            self._dsl: slice | np.ndarray = slice(int(h.dof_adr[0]), int(h.dof_adr[0]) + 7)
            self._qsl: slice | np.ndarray = slice(int(h.qpos_adr[0]), int(h.qpos_adr[0]) + 7)
            self._asl: slice | np.ndarray = slice(int(h.actuator_ids[0]), int(h.actuator_ids[0]) + 7)
        else:
            self._dsl, self._qsl, self._asl = h.dof_adr, h.qpos_adr, h.actuator_ids
        self._contiguous = isinstance(self._dsl, slice)
        self._tau_max = TORQUE_LIMITS.copy()
        self._neg_tau_max = -self._tau_max
        self.last_tau = np.zeros(7)
        self._vdata: mujoco.MjData | None = None
        self._v: DataViews | None = None

    def views(self, data: mujoco.MjData) -> DataViews:
        """Numpy views of ``data`` at the robot's entries (cached per ``MjData`` when contiguous)."""
        if data is self._vdata and self._v is not None:
            return self._v
        sid = self.handles.ee_site_id
        v = DataViews(
            qpos=data.qpos[self._qsl],
            qvel=data.qvel[self._dsl],
            bias=data.qfrc_bias[self._dsl],
            ctrl=data.ctrl[self._asl] if self._contiguous else None,
            site_xpos=data.site_xpos[sid],
            site_xmat=data.site_xmat[sid],
        )
        if self._contiguous:  # real views stay valid for the lifetime of ``data``
            self._vdata, self._v = data, v
        return v

    @abstractmethod
    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Joint torques [Nm], shape (7,), for the current ``data`` state (positions, ``qfrc_bias``)."""

    def _finish(self, tau: np.ndarray, data: mujoco.MjData) -> np.ndarray:
        if self.gravity_compensation:
            tau = tau + self.views(data).bias
        if self.clip_torque:
            tau = np.minimum(np.maximum(tau, self._neg_tau_max), self._tau_max)
        self.last_tau = tau
        return tau

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        """Compute torques and write them to ``data.ctrl`` at the Panda actuators; returns them (7,)."""
        tau = self.compute(data)
        v = self.views(data)
        if v.ctrl is not None:
            v.ctrl[:] = tau
        else:
            data.ctrl[self._asl] = tau
        return tau

    def step(self, data: mujoco.MjData, n: int = 1) -> None:
        """Run ``n`` physics steps with this controller closing the loop at every step (1 kHz).

        Each step is ``mj_step1`` (kinematics, Jacobians' inputs, ``qfrc_bias`` of the current
        state) -> controller -> ``mj_step2`` (dynamics, constraints, acceleration-stage sensors such
        as the F/T sensor, integration), MuJoCo's pattern for controllers without a one-step lag.
        Callers that use plain ``mj_step`` should call the controller after ``mj_forward`` /
        ``mj_step1``; right after ``mj_step`` the kinematics lag the state by one step.
        """
        m = self.model
        for _ in range(n):
            mujoco.mj_step1(m, data)
            self(data)
            mujoco.mj_step2(m, data)
