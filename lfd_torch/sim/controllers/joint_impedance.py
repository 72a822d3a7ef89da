"""Joint-space impedance controller and the joint-offset action of seed 002 eq. 2.

``tau = K_j (q_d - q) - D_j qd + h(q, qd)`` with ``h = data.qfrc_bias`` (gravity + Coriolis).
The action of seed 002 eq. 2 is a vector of 7 joint-angle increments ``a_t = [dtheta_1 ... dtheta_7]``:
:meth:`JointImpedanceController.apply_offset` adds it to the joint target (clipped per joint to
``max_offset`` and to the Franka joint limits); the impedance then tracks the new target.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import as_vector
from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.controllers.base import TorqueController
from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import JOINT_LOWER, JOINT_UPPER

__all__ = ["JointImpedanceController", "DEFAULT_JOINT_STIFFNESS", "DEFAULT_JOINT_DAMPING"]

#: Joint stiffness [Nm/rad] (the values of Franka's joint impedance example controller).
DEFAULT_JOINT_STIFFNESS = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
#: Joint damping [Nm s/rad] (Franka's example controller values).
DEFAULT_JOINT_DAMPING = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])


class JointImpedanceController(TorqueController):
    """Joint impedance with gravity/Coriolis compensation and a joint-offset action (seed 002 eq. 2).

    :param model: compiled Panda scene.
    :param stiffness: ``K_j`` diagonal [Nm/rad], scalar or (7,); default :data:`DEFAULT_JOINT_STIFFNESS`.
    :param damping: ``D_j`` diagonal [Nm s/rad], scalar or (7,); default :data:`DEFAULT_JOINT_DAMPING`.
    :param max_offset: per-joint bound of one offset action [rad], scalar or (7,) (default 0.05).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        stiffness: float | np.ndarray | None = None,
        damping: float | np.ndarray | None = None,
        *,
        max_offset: float | np.ndarray = 0.05,
        gravity_compensation: bool = True,
        clip_torque: bool = True,
        handles: PandaHandles | None = None,
    ) -> None:
        super().__init__(
            model, gravity_compensation=gravity_compensation, clip_torque=clip_torque, handles=handles
        )
        self.set_gains(
            DEFAULT_JOINT_STIFFNESS if stiffness is None else stiffness,
            DEFAULT_JOINT_DAMPING if damping is None else damping,
        )
        mo = np.broadcast_to(np.asarray(max_offset, dtype=np.float64), (7,)).copy()
        if np.any(mo <= 0):
            raise ValueError("max_offset must be > 0")
        self.max_offset = mo
        self.q_d: np.ndarray | None = None
        self._tau = np.zeros(7)

    def set_gains(self, stiffness: float | np.ndarray, damping: float | np.ndarray) -> None:
        """Set ``K_j`` and ``D_j`` (scalars or (7,), >= 0); takes effect at the next call."""
        k = np.broadcast_to(np.asarray(stiffness, dtype=np.float64), (7,)).copy()
        d = np.broadcast_to(np.asarray(damping, dtype=np.float64), (7,)).copy()
        if np.any(k < 0) or np.any(d < 0) or not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))):
            raise ValueError("joint stiffness and damping must be finite and >= 0")
        self.stiffness, self.damping = k, d

    def set_target(self, q_d: np.ndarray) -> None:
        """Joint target [rad], shape (7,), clipped to the joint limits."""
        self.q_d = np.clip(as_vector(q_d, 7, "q_d"), JOINT_LOWER, JOINT_UPPER)

    def hold_current(self, data: mujoco.MjData) -> None:
        """Set the target to the current joint angles."""
        self.q_d = data.qpos[self._qsl].copy()

    def apply_offset(self, delta: np.ndarray, data: mujoco.MjData | None = None) -> np.ndarray:
        """Seed 002 eq. 2 action: ``q_d <- clip(q_d + clip(delta, +-max_offset), joint limits)``.

        :param delta: joint-angle increments [rad], shape (7,).
        :param data: used to initialise ``q_d`` from the current joints when no target exists yet.
        :returns: the new target ``q_d`` (7,).
        """
        a = as_vector(delta, 7, "delta (joint offsets)")
        if self.q_d is None:
            if data is None:
                raise RuntimeError("no joint target yet: pass data or call set_target / hold_current")
            self.hold_current(data)
        assert self.q_d is not None
        self.q_d = np.clip(self.q_d + np.clip(a, -self.max_offset, self.max_offset), JOINT_LOWER, JOINT_UPPER)
        return self.q_d.copy()

    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """``K_j (q_d - q) - D_j qd + qfrc_bias``, clipped, shape (7,) (an internal buffer, also
        :attr:`last_tau`, overwritten by the next call)."""
        if self.q_d is None:
            self.hold_current(data)
        assert self.q_d is not None
        v = self._v if data is self._vdata else self.views(data)
        tau = self._tau
        _k.joint_torque(
            self.q_d, v.qpos, v.qvel, v.bias, self.stiffness, self.damping, self._flags, self._tau_max, tau
        )
        self.last_tau = tau
        return tau
