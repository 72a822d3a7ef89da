"""Inverse kinematics of the Panda tool with MuJoCo (damped least squares on ``mj_jacSite``)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import as_quat, as_vector, rotation_error
from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import JOINT_LOWER, JOINT_UPPER, Q_HOME

__all__ = ["IKResult", "solve_ik"]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    :ivar q: joint angles [rad], shape (7,), inside the joint limits.
    :ivar success: position error <= ``pos_tol`` and rotation error <= ``rot_tol``.
    :ivar pos_error: final position error [m]; rot_error: final rotation angle error [rad].
    :ivar iterations: iterations used (over all restarts).
    """

    q: np.ndarray
    success: bool
    pos_error: float
    rot_error: float
    iterations: int


def solve_ik(
    model: mujoco.MjModel,
    pos: np.ndarray,
    quat: np.ndarray,
    q_init: np.ndarray | None = None,
    *,
    q_posture: np.ndarray | None = None,
    site: str | None = None,
    data: mujoco.MjData | None = None,
    max_iters: int = 300,
    damping: float = 1e-3,
    posture_gain: float = 0.05,
    pos_tol: float = 1e-5,
    rot_tol: float = 1e-4,
    restarts: int = 8,
    seed: int = 0,
) -> IKResult:
    """Joint angles placing the EE site (or ``site``) at a world pose, within the joint limits.

    Damped least squares (Levenberg-Marquardt style) on MuJoCo's site Jacobian::

        dq = J^T (J J^T + lambda^2 I)^-1 e + (I - J^+ J) k_p (q_posture - q),   e = [p_d - p; rotvec]

    with joint limits enforced by clamping, then random restarts (seeded) when not converged. The
    model's own ``MjData`` is never touched: a scratch one is used (or the ``data`` passed).

    :param pos: desired site position [m], shape (3,).
    :param quat: desired site orientation (w, x, y, z), shape (4,) (normalised here).
    :param q_init: start configuration [rad], shape (7,); defaults to :data:`Q_HOME`.
    :param q_posture: null-space posture target, shape (7,); defaults to ``q_init``.
    :param site: site name, default :data:`~lfd_torch.sim.robot.panda.EE_SITE`.
    :param data: scratch ``MjData`` to use (its state is overwritten); a new one by default.
    :returns: :class:`IKResult` (the best solution found, ``success`` says whether it met tolerance).
    :raises ValueError: on wrong shapes / non-finite targets.
    """
    h = PandaHandles.from_model(model)
    pos = as_vector(pos, 3, "pos")
    quat = as_quat(quat, "quat")
    q0 = (
        Q_HOME.copy()
        if q_init is None
        else np.clip(np.asarray(q_init, dtype=np.float64), JOINT_LOWER, JOINT_UPPER)
    )
    if q0.shape != (7,):
        raise ValueError(f"q_init must have shape (7,), got {q0.shape}")
    qp = q0.copy() if q_posture is None else np.asarray(q_posture, dtype=np.float64)
    sid = h.ee_site_id if site is None else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise ValueError(f"site {site!r} not in model")
    d = mujoco.MjData(model) if data is None else data
    jac = np.zeros((6, model.nv))
    rng = np.random.default_rng(seed)
    best: IKResult | None = None
    total = 0
    lam2 = damping**2
    site_quat = np.empty(4)
    for attempt in range(restarts + 1):
        q = q0.copy() if attempt == 0 else rng.uniform(JOINT_LOWER * 0.9, JOINT_UPPER * 0.9)
        for _ in range(max_iters):
            total += 1
            d.qpos[h.qpos_adr] = q
            mujoco.mj_kinematics(model, d)
            mujoco.mj_comPos(model, d)
            mujoco.mju_mat2Quat(site_quat, d.site_xmat[sid])
            e = np.concatenate([pos - d.site_xpos[sid], rotation_error(quat, site_quat)])
            pe, re = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if pe <= pos_tol and re <= rot_tol:
                break
            mujoco.mj_jacSite(model, d, jac[:3], jac[3:], sid)
            j = jac[:, h.dof_adr]
            jjt = j @ j.T + lam2 * np.eye(6)
            dq = j.T @ np.linalg.solve(jjt, e)
            jpinv = j.T @ np.linalg.solve(jjt, np.eye(6))
            dq += (np.eye(7) - jpinv @ j) @ (posture_gain * (qp - q))
            step = np.max(np.abs(dq))
            if step > 0.3:
                dq *= 0.3 / step
            q = np.clip(q + dq, JOINT_LOWER, JOINT_UPPER)
        d.qpos[h.qpos_adr] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mju_mat2Quat(site_quat, d.site_xmat[sid])
        pe = float(np.linalg.norm(pos - d.site_xpos[sid]))
        re = float(np.linalg.norm(rotation_error(quat, site_quat)))
        ok = pe <= pos_tol and re <= rot_tol
        cand = IKResult(q=q.copy(), success=ok, pos_error=pe, rot_error=re, iterations=total)
        if (
            best is None
            or (cand.success and not best.success)
            or (cand.success == best.success and pe + 0.1 * re < best.pos_error + 0.1 * best.rot_error)
        ):
            best = cand
        if ok:
            break
    assert best is not None
    return IKResult(best.q, best.success, best.pos_error, best.rot_error, total)
