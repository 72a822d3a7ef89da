"""Shared pieces of the torque controllers: robot addresses, data views, torque output, gain checks."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import TORQUE_LIMITS

__all__ = ["DataViews", "TorqueController", "as_gain_matrix"]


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
    #: the EE site's quaternion: ``data.xquat`` of its body when the site is not rotated on it, else None
    site_quat: np.ndarray | None = None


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
        self._grav = bool(gravity_compensation)
        self._clip = bool(clip_torque)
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
        self._flags = 0
        self._update_flags()
        sid = self.handles.ee_site_id
        # an EE site not rotated on its body has that body's xquat as its orientation (no mat -> quat)
        unrotated = np.array_equal(model.site_quat[sid], [1.0, 0.0, 0.0, 0.0])
        self._site_body = int(model.site_bodyid[sid]) if unrotated else -1
        self._vdata: mujoco.MjData | None = None
        self._v: DataViews | None = None

    @property
    def gravity_compensation(self) -> bool:
        """Whether ``qfrc_bias`` is added to the torques."""
        return self._grav

    @gravity_compensation.setter
    def gravity_compensation(self, on: bool) -> None:
        self._grav = bool(on)
        self._update_flags()

    @property
    def clip_torque(self) -> bool:
        """Whether the torques are clipped to Franka's limits."""
        return self._clip

    @clip_torque.setter
    def clip_torque(self, on: bool) -> None:
        self._clip = bool(on)
        self._update_flags()

    def _update_flags(self) -> None:
        """Kernel flags (:mod:`lfd_torch.sim._kernels`): 4 gravity compensation, 8 clipping."""
        self._flags = 4 * int(self._grav) | 8 * int(self._clip)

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
            site_quat=data.xquat[self._site_body] if self._site_body >= 0 else None,
        )
        if self._contiguous:  # real views stay valid for the lifetime of ``data``
            self._vdata, self._v = data, v
        return v

    @abstractmethod
    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Joint torques [Nm], shape (7,), for the current ``data`` state (positions, ``qfrc_bias``)."""

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        """Compute torques and write them to ``data.ctrl`` at the Panda actuators; returns them (7,)."""
        tau = self.compute(data)
        v = self.views(data)
        if v.ctrl is not None:
            v.ctrl[:] = tau
        else:
            data.ctrl[self._asl] = tau
        return tau

    def run(self, data: mujoco.MjData, n: int, monitor: Callable[[int], bool] | None = None) -> None:
        """``n`` physics steps as :meth:`step`, calling ``monitor(i)`` after step ``i`` and stopping
        when it returns True (the task envs' loop). ``monitor`` must not change this controller's
        target or gains (subclasses hold them in local variables for the loop)."""
        m = self.model
        for i in range(n):
            mujoco.mj_step1(m, data)
            self(data)
            mujoco.mj_step2(m, data)
            if monitor is not None and monitor(i):
                return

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
