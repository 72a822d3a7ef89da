"""Cartesian impedance controller of seed 000 eq. 10 with a null-space posture term.

``tau = J^T (K [p_d - p; e_o] - D [v; w]) - J^T w_ff + h(q, qd) + N (k_n (q_n - q) - d_n qd)``

* ``J`` (6 x 7): ``mj_jacSite`` of the EE site (world axes, linear rows first).
* ``e_o``: orientation error ``log(q_d * conj(q))`` in world axes after the shortest-path sign
  choice (``q_d`` negated when ``q_d . q < 0``). **Log convention**: by default the full-angle
  rotation vector (``axis * theta``, i.e. 2 x seed 000 eq. 5), so ``K_ori`` is a true rotational
  stiffness in Nm/rad; ``orientation_log="half"`` uses the paper's half-angle log as written
  (then ``K_ori`` acts on ``theta / 2``: the effective stiffness is ``K_ori / 2``).
* ``w_ff`` (6,): feed-forward wrench in the project convention (environment on part, world axes,
  moment about the EE site, :mod:`lfd_torch.sim.robot.wrench`). ``-J^T w_ff`` makes the robot push
  with ``-w_ff``: replaying a recorded wrench reproduces the demonstrator's push.
* ``h``: ``data.qfrc_bias`` (gravity + Coriolis/centrifugal of robot, tool and held part).
* ``N = I - J^T J^{+T}`` with ``J^+ = J^T (J J^T + lambda^2 I)^{-1}`` (damped pseudo-inverse):
  a posture spring in the null space of the task (projector optionally refreshed only every
  ``null_space_period`` steps).

Gains (seed 000 sec. 3.2): approaching ``K_pos = 6000 N/m``, assembling ``3000 N/m``,
``K_ori = sqrt(K_pos)``, ``D_pos = 100``, ``D_ori = sqrt(D_pos) = 10``; :class:`ImpedanceGains` holds
them and :meth:`CartesianImpedanceController.set_gains` switches online (optionally ramped).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import as_quat, as_vector, rotation_error
from lfd_torch.impedance import D_POS, K_APPROACHING, K_ASSEMBLING, phase_gains, seed000_gains
from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.controllers.base import DataViews, TorqueController, as_gain_matrix
from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import Q_HOME

__all__ = ["ImpedanceGains", "CartesianImpedanceController"]


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal Cartesian impedance ``K = diag(k_pos I3, k_ori I3)``, ``D = diag(d_pos I3, d_ori I3)``.

    :ivar k_pos: translational stiffness [N/m]; k_ori: rotational stiffness [Nm/rad].
    :ivar d_pos: translational damping [N s/m]; d_ori: rotational damping [Nm s/rad].
    """

    k_pos: float
    k_ori: float
    d_pos: float
    d_ori: float

    @classmethod
    def seed000(cls, k_pos: float, d_pos: float = D_POS) -> ImpedanceGains:
        """Seed 000 sec. 3.2 rule: ``k_ori = sqrt(k_pos)``, ``d_ori = sqrt(d_pos)``
        (:func:`lfd_torch.impedance.seed000_gains`)."""
        return cls(**seed000_gains(k_pos, d_pos))

    @classmethod
    def at_phase(cls, phase: float) -> ImpedanceGains:
        """The envs' ``"pose"``-action gains at impedance phase ``phase`` in [0, 1]: ``k_pos`` linear
        from 6000 (approaching) to 3000 N/m (assembling), the rest by the seed 000 rule
        (:func:`lfd_torch.impedance.phase_gains`)."""
        return cls(**phase_gains(phase))

    @classmethod
    def approaching(cls) -> ImpedanceGains:
        """Seed 000 approaching phase: K_pos 6000 N/m, K_ori 77.5 Nm/rad, D 100 / 10."""
        return cls.seed000(K_APPROACHING)

    @classmethod
    def assembling(cls) -> ImpedanceGains:
        """Seed 000 assembling phase: K_pos 3000 N/m, K_ori 54.8 Nm/rad, D 100 / 10."""
        return cls.seed000(K_ASSEMBLING)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, D)``, each shape (6, 6)."""
        k = np.diag([self.k_pos] * 3 + [self.k_ori] * 3)
        d = np.diag([self.d_pos] * 3 + [self.d_ori] * 3)
        return k, d


class CartesianImpedanceController(TorqueController):
    """Torque-level Cartesian impedance of the EE site (seed 000 eq. 10), 1 kHz, MuJoCo functions only.

    :param model: compiled Panda scene.
    :param gains: :class:`ImpedanceGains` or ``(K, D)`` with each a scalar, (6,) diagonal or (6, 6).
        Default :meth:`ImpedanceGains.approaching`.
    :param null_stiffness: posture stiffness ``k_n`` [Nm/rad], scalar or (7,); 0 disables the term.
    :param null_damping: posture damping ``d_n`` [Nm s/rad]; default ``2 sqrt(k_n)`` (unit inertia).
    :param q_null: posture target [rad], shape (7,); default :data:`Q_HOME`.
    :param orientation_log: ``"full"`` (rotation vector, default) or ``"half"`` (seed 000 eq. 5).
    :param pinv_damping: ``lambda`` of the damped pseudo-inverse in ``N``.
    :param null_space_period: recompute the projector ``N`` every this many calls (default 1: exact
        at every call; 10 saves about 2 us per step, ``J`` moving < 1 % in 10 ms). The posture
        torque ``k_n (q_n - q) - d_n qd`` is evaluated at every call either way.
    :param gravity_compensation: add ``qfrc_bias``. :param clip_torque: clip to Franka's limits.

    Call :meth:`set_target` (pose, optional feed-forward), then ``controller(data)`` once per physics
    step (writes ``data.ctrl``) or :meth:`step`. With no target set, the first call holds the pose
    the robot is in.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        gains: ImpedanceGains | tuple[float | np.ndarray, float | np.ndarray] | None = None,
        *,
        null_stiffness: float | np.ndarray = 10.0,
        null_damping: float | np.ndarray | None = None,
        q_null: np.ndarray | None = None,
        orientation_log: Literal["full", "half"] = "full",
        pinv_damping: float = 1e-2,
        null_space_period: int = 1,
        gravity_compensation: bool = True,
        clip_torque: bool = True,
        handles: PandaHandles | None = None,
    ) -> None:
        super().__init__(
            model, gravity_compensation=gravity_compensation, clip_torque=clip_torque, handles=handles
        )
        if orientation_log not in ("full", "half"):
            raise ValueError(f"orientation_log must be 'full' or 'half', got {orientation_log!r}")
        self._full_angle = orientation_log == "full"
        self._sid = self.handles.ee_site_id
        self._jfull = np.zeros((6, model.nv))
        self._jacp, self._jacr = self._jfull[:3], self._jfull[3:]
        self._jac_is_full = model.nv == 7 and isinstance(self._dsl, slice) and self._dsl.start == 0
        self._jac = np.zeros((6, 7))
        self._quat = np.zeros(4)
        # kernel buffers (lfd_torch.sim._kernels.impedance_torque): parameters and work, views into them
        self._p = np.zeros(_k.P_SIZE)
        self._w = np.zeros(_k.W_SIZE)
        self._p[_k.P_TMAX : _k.P_TMAX + 7] = self._tau_max
        self._rb = self._w[_k.W_RB : _k.W_RB + 3]
        self._y = np.zeros(6)
        self._x = self._w[_k.W_X : _k.W_X + 12]
        self._x_p, self._x_r, self._x_v = self._x[:3], self._x[3:6], self._x[6:]
        # K and D live only in [K, -D] (exactly: -(-d) = d)
        self._KD = self._p[_k.P_KD : _k.P_KD + 72].reshape(6, 12)
        # strided views of the diagonals of K and -D in the parameter vector; whether the rest is 0
        self._k_diag = self._p[_k.P_KD : _k.P_KD + 72 : 13]
        self._nd_diag = self._p[_k.P_KD + 6 : _k.P_KD + 72 : 13]
        self._kd_diagonal = True
        self._ramp: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int] | None = None
        self._gains: ImpedanceGains | None = None  # the ImpedanceGains now in force (None: K, D given)
        self.set_gains(ImpedanceGains.approaching() if gains is None else gains)
        kn = np.broadcast_to(np.asarray(null_stiffness, dtype=np.float64), (7,)).copy()
        if np.any(kn < 0):
            raise ValueError("null_stiffness must be >= 0")
        self._p[_k.P_KN : _k.P_KN + 7] = kn
        self._p[_k.P_DN : _k.P_DN + 7] = (
            2.0 * np.sqrt(kn)
            if null_damping is None
            else np.broadcast_to(np.asarray(null_damping, dtype=np.float64), (7,))
        )
        self.q_null = Q_HOME.copy() if q_null is None else np.asarray(q_null, dtype=np.float64).copy()
        if self.q_null.shape != (7,):
            raise ValueError(f"q_null must have shape (7,), got {self.q_null.shape}")
        self._use_null = bool(np.any(kn > 0) or np.any(self.null_damping > 0))
        self._lam2 = float(pinv_damping) ** 2
        self._p[_k.P_LAM2] = self._lam2
        self._lam2_eye = self._lam2 * np.eye(6)
        if int(null_space_period) < 1:
            raise ValueError("null_space_period must be >= 1")
        self.null_space_period = int(null_space_period)
        self._null_count = 0
        self._eye7 = np.eye(7)
        self._null_proj = np.eye(7)
        self.pos_d: np.ndarray | None = None
        self.quat_d: np.ndarray | None = None
        self.wrench_ff = np.zeros(6)
        self._has_ff = False
        self._tau = self._w[_k.W_TAU : _k.W_TAU + 7]
        self._update_flags()

    def _update_flags(self) -> None:
        """Kernel flags: 1 feed-forward, 2 null space, 4 gravity compensation, 8 clipping."""
        super()._update_flags()
        self._flags |= (
            int(getattr(self, "_has_ff", False))
            | 2 * int(getattr(self, "_use_null", False))
            | 16 * int(not getattr(self, "_full_angle", True))
        )

    # ------------------------------------------------------------------ configuration
    @property
    def null_stiffness(self) -> np.ndarray:
        """Posture stiffness ``k_n`` (7,) [Nm/rad] (a view: in-place edits take effect)."""
        return self._p[_k.P_KN : _k.P_KN + 7]

    @null_stiffness.setter
    def null_stiffness(self, k: np.ndarray) -> None:
        self._p[_k.P_KN : _k.P_KN + 7] = np.broadcast_to(np.asarray(k, dtype=np.float64), (7,))

    @property
    def null_damping(self) -> np.ndarray:
        """Posture damping ``d_n`` (7,) [Nm s/rad] (a view: in-place edits take effect)."""
        return self._p[_k.P_DN : _k.P_DN + 7]

    @null_damping.setter
    def null_damping(self, d: np.ndarray) -> None:
        self._p[_k.P_DN : _k.P_DN + 7] = np.broadcast_to(np.asarray(d, dtype=np.float64), (7,))

    @property
    def full_angle(self) -> bool:
        """Whether ``e_o`` is the full-angle rotation vector (else seed 000 eq. 5's half-angle log)."""
        return self._full_angle

    @full_angle.setter
    def full_angle(self, on: bool) -> None:
        self._full_angle = bool(on)
        self._update_flags()

    @property
    def stiffness(self) -> np.ndarray:
        """Current ``K``, shape (6, 6) (a copy)."""
        return self._KD[:, :6].copy()

    @property
    def damping(self) -> np.ndarray:
        """Current ``D``, shape (6, 6) (a copy)."""
        return -self._KD[:, 6:]

    def set_gains(
        self,
        gains: ImpedanceGains | tuple[float | np.ndarray, float | np.ndarray],
        ramp_steps: int = 0,
    ) -> None:
        """Switch ``K`` and ``D`` online, without stopping (seed 000 sec. 3.2).

        :param gains: :class:`ImpedanceGains` or ``(K, D)`` (scalar, (6,) or (6, 6) each).
        :param ramp_steps: blend linearly from the current gains over this many control calls
            (0 = switch at the next call).
        """
        if isinstance(gains, ImpedanceGains):
            if ramp_steps == 0 and self._ramp is None:
                if gains != self._gains:  # (the envs set the same gains again at every policy step)
                    self._store_diagonal(gains)
                return
            k, d = gains.matrices()
        else:
            if len(gains) != 2:
                raise ValueError("gains must be ImpedanceGains or a pair (K, D)")
            k, d = as_gain_matrix(gains[0], 6, "K"), as_gain_matrix(gains[1], 6, "D")
        if ramp_steps < 0:
            raise ValueError("ramp_steps must be >= 0")
        if ramp_steps == 0:
            self._store_gains(k, d)
            self._ramp = None
            self._gains = gains if isinstance(gains, ImpedanceGains) else None
        else:
            self._ramp = (self.stiffness, self.damping, k, d, 0, int(ramp_steps))

    def set_target(
        self,
        pos: np.ndarray,
        quat: np.ndarray | None = None,
        wrench_ff: np.ndarray | None = None,
        *,
        checked: bool = False,
    ) -> None:
        """Desired EE pose and (optionally) the feed-forward wrench.

        :param pos: desired EE-site position [m], world, shape (3,).
        :param quat: desired orientation (w, x, y, z), shape (4,) (normalised); None keeps the old one.
        :param wrench_ff: feed-forward ``w_ff`` (6,), project convention (environment on part, world
            axes, moment about the EE site); None leaves it unchanged, use zeros to clear it.
        :param checked: the caller guarantees finite float arrays of these shapes and a quaternion
            of norm >= 1e-6 (the envs' ``step`` checks its actions): the same copies and the same
            normalisation, without the checks.
        """
        if not checked:
            self.pos_d = as_vector(pos, 3, "pos")
            if quat is not None:
                self.quat_d = as_quat(quat, "quat")
            if wrench_ff is not None:
                self.set_feedforward(wrench_ff)
            return
        self.pos_d = np.array(pos, dtype=np.float64)
        if quat is not None:
            q = np.array(quat, dtype=np.float64)
            self.quat_d = q / math.sqrt(float(q @ q))  # the arithmetic of as_quat
        if wrench_ff is not None:
            self._store_feedforward(np.array(wrench_ff, dtype=np.float64))

    def set_feedforward(self, wrench_ff: np.ndarray) -> None:
        """Feed-forward wrench ``w_ff`` (6,) of eq. 10 (environment-on-part convention)."""
        self._store_feedforward(as_vector(wrench_ff, 6, "wrench_ff"))

    def _store_feedforward(self, w: np.ndarray) -> None:
        self.wrench_ff = w
        has_ff = bool(w.any())
        if has_ff != self._has_ff:  # the kernel's flags change only with it
            self._has_ff = has_ff
            self._update_flags()

    def hold_current_pose(self, data: mujoco.MjData) -> None:
        """Set the target to the EE pose in ``data`` (after ``mj_forward``)."""
        self.pos_d = data.site_xpos[self._sid].copy()
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self._sid])
        self.quat_d = self._quat.copy()

    # ------------------------------------------------------------------ control law
    def jacobian(self, data: mujoco.MjData) -> np.ndarray:
        """EE-site Jacobian at the robot dofs, ``[J_v; J_w]`` shape (6, 7) (internal buffer)."""
        mujoco.mj_jacSite(self.model, data, self._jacp, self._jacr, self._sid)
        if self._jac_is_full:
            return self._jfull
        self._jac[:3] = self._jacp[:, self._dsl]
        self._jac[3:] = self._jacr[:, self._dsl]
        return self._jac

    def orientation_error(self, data: mujoco.MjData) -> np.ndarray:
        """``e_o`` of eq. 10 in world axes, shape (3,): shortest-path log of ``q_d * conj(q)``.

        Full angle (rotation vector) by default, half of it with ``orientation_log="half"``.
        """
        if self.quat_d is None:
            raise RuntimeError("no target orientation: call set_target or hold_current_pose first")
        return rotation_error(self.quat_d, self._site_quat(data), self.full_angle)

    def _site_quat(self, data: mujoco.MjData) -> np.ndarray:
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self._sid])
        return self._quat

    def compute(self, data: mujoco.MjData) -> np.ndarray:
        """Joint torques of eq. 10 (+ null-space posture), shape (7,); see the module docstring.

        Returns an internal buffer (also :attr:`last_tau`) that the next call overwrites: copy it to
        keep it. One ``mj_jacSite`` into preallocated buffers, MuJoCo's quaternion functions for
        ``e_o`` and one compiled kernel (:func:`lfd_torch.sim._kernels.impedance_torque`) for the
        rest: no allocation per call.
        """
        if self.pos_d is None or self.quat_d is None:
            self.hold_current_pose(data)
        if self._ramp is not None:
            self._advance_ramp()
        v = self._v if data is self._vdata else self.views(data)
        jac = self.jacobian(data)
        # e_o: q_d = q * exp(r_body) (mju_subQuat, wrapped to the shortest path), world axes = R r_body
        q = v.site_quat
        if q is None:
            q = self._quat
            mujoco.mju_mat2Quat(q, v.site_xmat)
        mujoco.mju_subQuat(self._rb, self.quat_d, q)
        tau = self._tau
        if self.null_space_period == 1 or not self._use_null:
            _k.impedance_torque(
                jac, self.pos_d, v.site_xpos, v.site_xmat, v.qpos, v.qvel, v.bias, self.wrench_ff,
                self.q_null, self._p, self._flags, self._w,
            )  # fmt: skip
        else:
            self._compute_periodic_null(jac, v, tau)
        self.last_tau = tau
        return tau

    def _loop_args(self, data: mujoco.MjData) -> tuple | None:
        """The arguments of the per-step calls of :meth:`compute` for a loop in which the target and
        gains stay fixed, or None where :meth:`compute` takes another path (a gain ramp, the periodic
        null-space projector, a rotated EE site, robot entries not contiguous or not first)."""
        if self.pos_d is None or self.quat_d is None:
            self.hold_current_pose(data)
        v = self.views(data)
        if (
            self._ramp is not None
            or (self.null_space_period != 1 and self._use_null)
            or v.site_quat is None
            or v.ctrl is None
            or not self._jac_is_full
        ):
            return None
        kernel_args = (
            self._jfull, self.pos_d, v.site_xpos, v.site_xmat, v.qpos, v.qvel, v.bias,
            self.wrench_ff, self.q_null, self._p, self._flags, self._w,
        )  # fmt: skip
        return (self._jacp, self._jacr, self._sid), (self._rb, self.quat_d, v.site_quat), kernel_args, v.ctrl

    def run(self, data: mujoco.MjData, n: int, monitor: Callable[[int], bool] | None = None) -> None:
        """``n`` physics steps with this law (:meth:`TorqueController.run`), the calls of
        :meth:`compute` inlined: ``mj_step1``, ``mj_jacSite``, ``mju_subQuat``, the kernel, the
        ``ctrl`` copy, ``mj_step2`` (the same calls with the same arguments; no Python call layers)."""
        args = self._loop_args(data)
        if args is None:
            super().run(data, n, monitor)
            return
        self._run_loop(data, n, args, monitor)

    def _run_loop(
        self,
        data: mujoco.MjData,
        n: int,
        args: tuple,
        monitor: Callable[[int], bool] | None = None,
        before_law: Callable[[], bool] | None = None,
    ) -> None:
        """The 1 kHz loop of :meth:`run` (and of the admittance controller's ``run``, whose outer
        update goes in ``before_law``) on the :meth:`_loop_args` ``args``: per physics step
        ``mj_step1``, then ``before_law()`` when given (True: the target ``pos_d`` / ``quat_d`` has
        changed, the loop takes the new one), ``mj_jacSite``, ``mju_subQuat``, the kernel, the
        ``ctrl`` copy, ``mj_step2`` and ``monitor(i)`` (stop when it returns True)."""
        (jp, jr, sid), sub_args, kernel_args, ctrl = args
        m, tau = self.model, self._tau
        step1, step2, jac_site, sub_quat = (
            mujoco.mj_step1,
            mujoco.mj_step2,
            mujoco.mj_jacSite,
            mujoco.mju_subQuat,
        )
        kernel = _k.impedance_torque
        self.last_tau = tau
        for i in range(n):
            step1(m, data)
            if before_law is not None and before_law():
                sub_args = (sub_args[0], self.quat_d, sub_args[2])
                kernel_args = (*kernel_args[:1], self.pos_d, *kernel_args[2:])
            jac_site(m, data, jp, jr, sid)
            sub_quat(*sub_args)
            kernel(*kernel_args)
            ctrl[:] = tau
            step2(m, data)
            if monitor is not None and monitor(i):
                return

    def _compute_periodic_null(self, jac: np.ndarray, v: DataViews, tau: np.ndarray) -> None:
        """``null_space_period > 1``: the projector ``N`` is refreshed every that many calls."""
        qd = v.qvel
        self._x_r[:] = v.site_xmat.reshape(3, 3) @ self._rb
        if not self.full_angle:
            self._x_r *= 0.5
        np.subtract(self.pos_d, v.site_xpos, out=self._x_p)
        np.dot(jac, qd, out=self._x_v)
        wrench = self._KD @ self._x  # K e - D [v; w]
        if self._has_ff:
            wrench -= self.wrench_ff
        tau[:] = jac.T @ wrench
        t0 = self.null_stiffness * (self.q_null - v.qpos) - self.null_damping * qd
        self._null_count -= 1
        if self._null_count <= 0:
            self._null_count = self.null_space_period
            a = jac @ jac.T
            a += self._lam2_eye
            self._null_proj = self._eye7 - jac.T @ np.linalg.solve(a, jac)
        tau += self._null_proj @ t0
        if self.gravity_compensation:
            tau += v.bias
        if self.clip_torque:
            np.maximum(tau, self._neg_tau_max, out=tau)
            np.minimum(tau, self._tau_max, out=tau)

    @property
    def last_error(self) -> np.ndarray:
        """Pose error ``[p_d - p; e_o]`` (6,) of the last :meth:`compute` (a copy)."""
        return self._x[:6].copy()

    def _advance_ramp(self) -> None:
        assert self._ramp is not None
        k0, d0, k1, d1, i, n = self._ramp
        i += 1
        a = i / n
        self._store_gains((1 - a) * k0 + a * k1, (1 - a) * d0 + a * d1)
        self._ramp = None if i >= n else (k0, d0, k1, d1, i, n)

    def _store_gains(self, k: np.ndarray, d: np.ndarray) -> None:
        self._gains = None
        self._KD[:, :6] = k  # (6, 12): wrench = [K, -D] [e; twist]
        self._KD[:, 6:] = -d
        self._kd_diagonal = False

    def _store_diagonal(self, g: ImpedanceGains) -> None:
        """:meth:`_store_gains` of ``g.matrices()`` without building them (the diagonals in place)."""
        if not self._kd_diagonal:
            self._KD[:] = 0.0
            self._kd_diagonal = True
        kp, ko, dp, do = g.k_pos, g.k_ori, -g.d_pos, -g.d_ori
        self._k_diag[:] = (kp, kp, kp, ko, ko, ko)
        self._nd_diag[:] = (dp, dp, dp, do, do, do)
        self._gains = g
