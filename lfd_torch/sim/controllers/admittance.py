"""Admittance (force-driven) controller of seed 003 eq. 1-3 over an inner Cartesian impedance.

Outer loop (default 125 Hz, seed 003 sec. 5.1): with the measured contact wrench ``f_e`` and the
desired ``f_d`` (both in the project convention: environment on part, moment about the EE site,
axes of the task frame ``R``, :mod:`lfd_torch.sim.robot.wrench`)::

    M_d xdd_c + K_D xd_c + K_P (x_c - x_0) = f_e - f_d                    (eq. 1; eq. 2 for K_P = 0)

integrated over the outer period ``T`` into a commanded pose ``x_c`` (eq. 3), which the inner
Cartesian impedance (:class:`~lfd_torch.sim.controllers.CartesianImpedanceController`, stiff gains)
tracks at every physics step (1 kHz). Rotations are integrated as angular velocity (geometric, the
``T(x_e)`` of eq. 1 is the identity because we do not use Euler angles) and composed onto the
commanded orientation with the quaternion exponential, in the task frame's axes.

Action: the desired 5-D wrench ``[f_x, f_y, f_z, m_x, m_y]`` (seed 003 eq. 17) in the task frame;
the z moment is regulated to 0 with rotation about the task z held by the inner stiffness (not
admitted). With the default task frame = world (z up), pressing down with 25 N is ``f_z = +25``,
matching seed 003's action range ``f_z in [20, 30] N``. The policy rate (2 Hz in seed 003) is the
environment's business: hold an action for as many :meth:`step` calls as needed.

Discretisation: eq. 3 as written is explicit Euler, which is unstable when ``T K_D / M_d > 2``; seed
003's sec. 5.1 values give 3.2 (x, y) and 6.4 (z) at 125 Hz. The default ``"exact"`` uses the exact
zero-order-hold solution of the same linear ODE (identical continuous law, stable for any ``T``);
``"euler"`` reproduces eq. 3 literally and refuses unstable settings.

Fixed-force use (a constant ``f_d``, no learning) is seed 003's "pure impedance control" baseline.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import rotvec_to_quat
from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.controllers.cartesian_impedance import CartesianImpedanceController, ImpedanceGains
from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.wrench import FTReader, contact_wrench

__all__ = [
    "AdmittanceController",
    "SEED003_MASS",
    "SEED003_DAMPING",
    "SEED003_ACTION_LOW",
    "SEED003_ACTION_HIGH",
]

#: seed 003 sec. 5.1: M_d = diag(0.67, 0.67, 0.67, 0.017, 0.017, 0.017).
SEED003_MASS = np.array([0.67, 0.67, 0.67, 0.017, 0.017, 0.017])
#: seed 003 sec. 5.1: K_D = diag(266.7, 266.7, 533.3, 3.3, 3.3, 3.3).
SEED003_DAMPING = np.array([266.7, 266.7, 533.3, 3.3, 3.3, 3.3])
#: seed 003 sec. 5.1 action limits [fx, fy, fz, mx, my] (N, Nm).
SEED003_ACTION_LOW = np.array([-5.0, -5.0, 20.0, -0.5, -0.5])
SEED003_ACTION_HIGH = np.array([5.0, 5.0, 30.0, 0.5, 0.5])


class AdmittanceController:
    """Desired-force admittance (outer, ``outer_period``) over a stiff Cartesian impedance (inner, 1 kHz).

    :param model: compiled Panda scene (timestep must divide ``outer_period``).
    :param mass: ``M_d`` diagonal, shape (6,); default :data:`SEED003_MASS`.
    :param damping: ``K_D`` diagonal, shape (6,); default :data:`SEED003_DAMPING`.
    :param stiffness: ``K_P`` diagonal (6,) of eq. 1 (spring to the reset pose); default 0 (eq. 2).
    :param outer_period: admittance period ``T`` [s]; default 1/125.
    :param inner_gains: gains of the inner impedance; default K_pos 6000 N/m, K_ori 200 Nm/rad,
        D_pos 150, D_ori 12 (stiff, so the command, not the inner spring, sets the compliance).
    :param frame_rotation: world-from-task rotation ``R`` (3, 3) in which action and admittance are
        expressed (e.g. the hole frame); default identity (world axes).
    :param discretization: ``"exact"`` (default) or ``"euler"`` (eq. 3 literally).
    :param max_velocity: bound on the commanded translational / angular speed [m/s, rad/s].
    :param filter_wrench: average the F/T reading over the outer period (True) or sample it.
    :param null_stiffness: posture stiffness of the inner impedance [Nm/rad].
    :param null_space_period: inner impedance's null-space projector refresh period (steps).

    Use: ``reset(data)`` (after ``mj_forward``), ``set_desired_wrench(a)`` (5-D), then ``step(data, n)``
    or call ``controller(data)`` once per physics step between ``mj_step1`` and ``mj_step2``.

    Safety envelope: set :attr:`workspace` to a callable ``(pos (3,), quat (4,)) -> str | None`` (the
    new commanded EE pose, world frame); it is called at every outer update *before* the command is
    applied. When it returns a reason, the command is not applied and stays frozen at the last pose
    inside the envelope (velocity zeroed) until :meth:`reset`, and :attr:`violation` holds the reason
    (the task env ends the episode on it). ``None`` (default) disables the check.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        mass: np.ndarray | None = None,
        damping: np.ndarray | None = None,
        stiffness: np.ndarray | None = None,
        outer_period: float = 1.0 / 125.0,
        inner_gains: ImpedanceGains | None = None,
        frame_rotation: np.ndarray | None = None,
        discretization: Literal["exact", "euler"] = "exact",
        max_velocity: tuple[float, float] = (0.25, 1.0),
        filter_wrench: bool = True,
        null_stiffness: float = 10.0,
        null_space_period: int = 1,
        handles: PandaHandles | None = None,
    ) -> None:
        self.model = model
        self.handles = handles or PandaHandles.from_model(model)
        self.mass = self._diag6(SEED003_MASS if mass is None else mass, "mass", positive=True)
        self.damp = self._diag6(SEED003_DAMPING if damping is None else damping, "damping", positive=True)
        self.stiff = self._diag6(np.zeros(6) if stiffness is None else stiffness, "stiffness", positive=False)
        ratio = outer_period / model.opt.timestep
        if outer_period <= 0 or abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"outer_period {outer_period} must be a positive multiple of the timestep "
                f"{model.opt.timestep}"
            )
        self.outer_period = float(outer_period)
        self.inner_steps = int(round(ratio))
        if discretization not in ("exact", "euler"):
            raise ValueError(f"discretization must be 'exact' or 'euler', got {discretization!r}")
        if discretization == "euler" and np.any(outer_period * self.damp / self.mass > 2.0):
            raise ValueError(
                "explicit Euler (seed 003 eq. 3) is unstable: T K_D / M_d = "
                f"{outer_period * self.damp / self.mass} exceeds 2; use discretization='exact'"
            )
        self.discretization = discretization
        self.frame_rotation = np.eye(3) if frame_rotation is None else frame_rotation
        self.max_velocity = (float(max_velocity[0]), float(max_velocity[1]))
        if not (self.max_velocity[0] > 0 and self.max_velocity[1] > 0):
            raise ValueError(f"max_velocity must be positive (m/s, rad/s), got {max_velocity}")
        self.filter_wrench = bool(filter_wrench)
        self.inner = CartesianImpedanceController(
            model,
            inner_gains if inner_gains is not None else ImpedanceGains(6000.0, 200.0, 150.0, 12.0),
            null_stiffness=null_stiffness,
            null_space_period=null_space_period,
            handles=self.handles,
        )
        self._A, self._B, self._C, self._E = self._coefficients()
        self._coef = np.stack([self._A, self._B, self._C, self._E])
        self._has_stiffness = bool(np.any(self.stiff > 0))
        self._upd = np.zeros(18)  # the compiled outer step's output
        self.desired = np.zeros(6)
        #: safety envelope on the commanded pose (see the class docstring); None = unbounded
        self.workspace: Callable[[np.ndarray, np.ndarray], str | None] | None = None
        #: why the command left the envelope (None while inside); cleared by reset()
        self.violation: str | None = None
        self._vel = np.zeros(6)  # xd_c in task axes
        self._disp = np.zeros(6)  # x_c - x_0 in task axes (position; integrated rotation vector)
        self._pos0 = np.zeros(3)
        self._quat0 = np.array([1.0, 0.0, 0.0, 0.0])
        self._count = 0
        self._acc = np.zeros(6)
        self._nacc = 0
        self.last_wrench = np.zeros(6)
        h = self.handles
        self._ft_idx = np.r_[h.force_adr : h.force_adr + 3, h.torque_adr : h.torque_adr + 3]
        # force and torque sensors are declared back to back: one contiguous (6,) view of sensordata
        self._ft_slice = slice(h.force_adr, h.force_adr + 6) if h.torque_adr == h.force_adr + 3 else None
        self._sd_data: mujoco.MjData | None = None
        self._sd_view = np.zeros(6)
        self._ft: FTReader | None = None
        self._ready = False

    @property
    def frame_rotation(self) -> np.ndarray:
        """World-from-task rotation (3, 3) of the action / admittance axes (a copy)."""
        return self._rot.copy()

    @frame_rotation.setter
    def frame_rotation(self, rotation: np.ndarray) -> None:
        rot = np.asarray(rotation, dtype=np.float64)
        if (
            rot.shape != (3, 3)
            or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6)
            or np.linalg.det(rot) < 0
        ):
            raise ValueError("frame_rotation must be a (3, 3) rotation matrix")
        self._rot = rot.copy()
        self._rot_identity = bool(np.array_equal(rot, np.eye(3)))

    def set_admittance(
        self,
        mass: np.ndarray | None = None,
        damping: np.ndarray | None = None,
        stiffness: np.ndarray | None = None,
    ) -> None:
        """Change ``M_d`` / ``K_D`` / ``K_P`` (diagonals (6,)) online; None keeps the current value."""
        m = self.mass if mass is None else self._diag6(mass, "mass", positive=True)
        k = self.damp if damping is None else self._diag6(damping, "damping", positive=True)
        if self.discretization == "euler" and np.any(self.outer_period * k / m > 2.0):
            raise ValueError("explicit Euler (seed 003 eq. 3) would be unstable with these M_d, K_D")
        self.mass, self.damp = m, k
        if stiffness is not None:
            self.stiff = self._diag6(stiffness, "stiffness", positive=False)
        self._A, self._B, self._C, self._E = self._coefficients()
        self._coef = np.stack([self._A, self._B, self._C, self._E])
        self._has_stiffness = bool(np.any(self.stiff > 0))

    @staticmethod
    def _diag6(x: np.ndarray, name: str, positive: bool) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite (6,) diagonal, got shape {a.shape}")
        if (positive and np.any(a <= 0)) or np.any(a < 0):
            raise ValueError(f"{name} entries must be {'> 0' if positive else '>= 0'}: {a}")
        return a

    # ------------------------------------------------------------------ interface
    def reset(self, data: mujoco.MjData) -> None:
        """Start from the current EE pose (``x_c = x_0 = x``, ``xd_c = 0``); call after ``mj_forward``."""
        self.inner.hold_current_pose(data)
        assert self.inner.pos_d is not None and self.inner.quat_d is not None
        self._pos0 = self.inner.pos_d.copy()
        self._quat0 = self.inner.quat_d.copy()
        self._vel[:] = 0.0
        self._disp[:] = 0.0
        self._count = 0
        self._acc[:] = 0.0
        self._nacc = 0
        self.violation = None
        self._ready = True

    def set_desired_wrench(self, action: np.ndarray) -> None:
        """Desired contact wrench ``f_d``: the 5-D action ``[f_x, f_y, f_z, m_x, m_y]`` (seed 003) or 6-D.

        Environment-on-part convention in the task frame's axes (world by default); ``m_z`` = 0 for 5-D.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape not in ((5,), (6,)) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be a finite (5,) [fx, fy, fz, mx, my] or (6,) wrench, got {a!r}")
        self.desired[:] = 0.0
        self.desired[: a.shape[0]] = a

    @property
    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Current command ``x_c``: position [m] (3,), quaternion (w, x, y, z) (4,), world frame."""
        if self.inner.pos_d is None or self.inner.quat_d is None:
            raise RuntimeError("call reset(data) first")
        return self.inner.pos_d.copy(), self.inner.quat_d.copy()

    def _coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-axis ``(A, B, C, E)`` of one outer step: ``xd' = A xd + B u``, ``dx = C xd + E u``.

        ``u = f_e - f_d - K_P (x_c - x_0)``. Exact ZOH: ``A = e^{-aT}``, ``B = (1 - A) / K_D``,
        ``C = (1 - A) / a``, ``E = T / K_D - C / K_D`` with ``a = K_D / M_d``. Euler (eq. 3):
        ``A = 1 - T a``, ``B = T / M_d``, ``C = T A``, ``E = T^2 / M_d``. Axis 6 (task z rotation) is 0.
        """
        T, m, k = self.outer_period, self.mass, self.damp
        a = k / m
        if self.discretization == "euler":
            A = 1.0 - T * a
            B = T / m
            C = T * A
            E = T * T / m
        else:
            A = np.exp(-a * T)
            B = (1.0 - A) / k
            C = (1.0 - A) / a
            E = T / k - C / k
        out = []
        for x in (A, B, C, E):
            x = np.array(x, dtype=np.float64)
            x[5] = 0.0  # rotation about the task z is not admitted (5-D action)
            out.append(x)
        return out[0], out[1], out[2], out[3]

    def _update_command(self, f_e: np.ndarray) -> None:
        """One outer-loop step of eq. 3 (task axes), then the command pose in world axes."""
        if self.violation is not None:
            return  # frozen at the last command inside the safety envelope
        assert self.inner.pos_d is not None and self.inner.quat_d is not None
        # u, the new velocity and step, the speed bounds (safety: a free-space command cannot run
        # away) and the new position, compiled (lfd_torch.sim._kernels.admittance_update)
        out = self._upd
        _k.admittance_update(
            f_e, self.desired, self.stiff, self._has_stiffness, self._disp, self._vel, self._coef,
            self.max_velocity[0], self.max_velocity[1], self._rot, self._rot_identity,
            self.inner.pos_d, out,
        )  # fmt: skip
        q = np.empty(4)
        # world increment: exp(dr) * q_c
        mujoco.mju_mulQuat(q, rotvec_to_quat(out[15:18]), self.inner.quat_d)
        mujoco.mju_normalize4(q)
        pos = out[12:15].copy()
        if self.workspace is not None:
            reason = self.workspace(pos, q)
            if reason is not None:
                self.violation = reason
                self._vel[:] = 0.0
                return
        self._vel[:] = out[0:6]
        self._disp += out[6:12]
        self.inner.pos_d = pos
        self.inner.quat_d = q

    def measured_wrench(self, data: mujoco.MjData) -> np.ndarray:
        """Contact wrench in the task axes (environment on part, moment about the EE site), (6,)."""
        return self._to_task(contact_wrench(self.model, data, self.handles))

    def _to_task(self, w: np.ndarray) -> np.ndarray:
        if self._rot_identity:
            return w
        return (w.reshape(2, 3) @ self._rot).reshape(6)

    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Joint torques for this physics step (7,); runs the outer update every ``inner_steps`` calls."""
        if not self._ready:
            self.reset(data)
        if self.filter_wrench:
            if self._ft_slice is None:
                self._acc += data.sensordata[self._ft_idx]
            else:
                if data is not self._sd_data:  # cache a view of this MjData's F/T entries
                    self._sd_data, self._sd_view = data, data.sensordata[self._ft_slice]
                self._acc += self._sd_view
            self._nacc += 1
        self._count += 1
        if self._count >= self.inner_steps:
            self._outer_update(data)
        return self.inner.compute(data)

    def _outer_update(self, data: mujoco.MjData) -> None:
        """The outer step: the averaged (or current) wrench in task axes, then :meth:`_update_command`."""
        self._count = 0
        if self.filter_wrench:
            raw = self._acc / max(self._nacc, 1)
            self._acc[:] = 0.0
            self._nacc = 0
            if self._ft is None or self._ft.data is not data:
                self._ft = FTReader(self.model, data, self.handles)
            f_e = self._to_task(self._ft.read(raw=raw))
        else:
            f_e = self.measured_wrench(data)
        self.last_wrench = f_e
        self._update_command(f_e)

    def run(self, data: mujoco.MjData, n: int, monitor: Callable[[int], bool] | None = None) -> None:
        """``n`` physics steps (``mj_step1`` -> controller -> ``mj_step2``, then ``monitor(i)``, stop
        when it returns True), the calls of :meth:`compute` inlined where the inner law allows it:
        the inner impedance's 1 kHz loop (``CartesianImpedanceController._run_loop``, the one
        :meth:`CartesianImpedanceController.run` runs) with the F/T sum and the outer update before
        the law at each step: the same calls with the same arguments."""
        if not self._ready:
            self.reset(data)
        inner = self.inner
        args = inner._loop_args(data) if self.filter_wrench and self._ft_slice is not None else None
        if args is None:
            for i in range(n):
                mujoco.mj_step1(self.model, data)
                self(data)
                mujoco.mj_step2(self.model, data)
                if monitor is not None and monitor(i):
                    return
            return
        if data is not self._sd_data:
            self._sd_data, self._sd_view = data, data.sensordata[self._ft_slice]
        acc, sd, every = self._acc, self._sd_view, self.inner_steps

        def before_law() -> bool:
            """The F/T sum, the step count and, every ``inner_steps`` steps, the outer update."""
            np.add(acc, sd, out=acc)
            self._nacc += 1
            self._count += 1
            if self._count >= every:
                self._outer_update(data)  # a new command: the loop takes the new target
                return True
            return False

        inner._run_loop(data, n, args, monitor, before_law)

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        """Compute and write ``data.ctrl`` at the Panda actuators; returns the torques (7,)."""
        tau = self.compute(data)
        v = self.inner.views(data)
        if v.ctrl is not None:
            v.ctrl[:] = tau
        else:
            data.ctrl[self.handles.actuator_ids] = tau
        return tau

    def step(self, data: mujoco.MjData, n: int = 1) -> None:
        """``n`` physics steps (``mj_step1`` -> controller -> ``mj_step2``)."""
        m = self.model
        for _ in range(n):
            mujoco.mj_step1(m, data)
            self(data)
            mujoco.mj_step2(m, data)
