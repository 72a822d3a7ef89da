r"""Quaternion helpers in numpy for the simulation (the 1 kHz loop, scene building, task frames).

The one numpy counterpart of the torch module :mod:`lfd_torch.geometry.quaternion` (same
conventions: ``(w, x, y, z)``, Hamilton product, active rotation matrices, shortest path on the
double cover); ``tests/geometry/test_quat_np.py`` checks that the two agree to 1e-12 on random input
and that no other module defines these functions. Inside the controllers' per-step law MuJoCo's own
``mju_`` functions are used where one exists (``mju_mat2Quat``, ``mju_subQuat``, ``mju_mulQuat``);
:func:`quat_mul` and :func:`quat_to_matrix` evaluate the very expressions of ``mju_mulQuat`` /
``mju_quat2Mat`` (bitwise equal for single quaternions, checked by the same test).

All functions take leading batch dimensions (``(..., 4)``, ``(..., 3)``, ``(..., 3, 3)``) and return
float64 arrays; none of them normalises its input silently except :func:`as_quat`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "as_quat",
    "as_vector",
    "axis_angle_to_quat",
    "matrix_to_quat",
    "quat_conj",
    "quat_mul",
    "quat_slerp",
    "quat_to_matrix",
    "rotation_error",
    "rotvec_to_quat",
]


# ---------------------------------------------------------------------------------------- validators
def as_vector(x: object, size: int, name: str) -> np.ndarray:
    """``x`` as a finite float64 array of shape ``(size,)`` (a copy); ``ValueError`` naming ``name``."""
    a = np.array(x, dtype=np.float64)
    if a.shape != (size,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite ({size},) array, got {a!r}")
    return a


def as_quat(q: object, name: str, *, eps: float = 1e-9) -> np.ndarray:
    """``q`` as a unit quaternion (4,) (normalised copy); ``ValueError`` for a wrong shape, NaN / inf
    or a norm below ``eps`` (a zero quaternion has no rotation), naming ``name``."""
    a = np.array(q, dtype=np.float64)
    n = math.sqrt(float(a @ a)) if a.shape == (4,) else 0.0  # = np.linalg.norm(a), cheaper
    if a.shape != (4,) or not math.isfinite(n) or n < eps:
        raise ValueError(f"{name} must be a finite non-zero (4,) quaternion (w, x, y, z), got {a!r}")
    return a / n


def _q(q: object, name: str) -> np.ndarray:
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"{name} must have shape (..., 4) with components (w, x, y, z), got {a.shape}")
    return a


def _v3(v: object, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


# ------------------------------------------------------------------------------------------- algebra
def quat_mul(p: object, q: object) -> np.ndarray:
    """Hamilton product ``p * q``, ``(..., 4)`` broadcast (the expressions of ``mju_mulQuat``)."""
    p, q = _q(p, "p"), _q(q, "q")
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        axis=-1,
    )


def quat_conj(q: object) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)`` (the inverse of a unit quaternion), ``(..., 4)``."""
    q = _q(q, "q")
    return np.concatenate((q[..., :1], -q[..., 1:]), axis=-1)


def axis_angle_to_quat(axis: object, angle: object) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` [rad] ``(...)`` about ``axis`` ``(..., 3)`` (normalised
    here; a zero axis raises ``ValueError``)."""
    a = _v3(axis, "axis")
    n = _norm(a)
    if np.any(~(n > 0)) or not np.all(np.isfinite(n)):
        raise ValueError(f"axis must be non-zero and finite, got {a!r}")
    a = a / np.asarray(n)[..., None]
    h = np.asarray(angle, dtype=np.float64)[..., None] / 2
    c, s = np.cos(h), np.sin(h)
    c, s, a = np.broadcast_arrays(c, s, a)
    return np.concatenate((c[..., :1], s * a), axis=-1)


def rotvec_to_quat(rotvec: object) -> np.ndarray:
    """Unit quaternion of a rotation vector ``theta n`` (full angle), ``(..., 3) -> (..., 4)``;
    ``(1, r / 2)`` below ``|r| < 1e-12`` (its first-order limit)."""
    r = _v3(rotvec, "rotvec")
    if r.ndim == 1:  # one vector (the admittance's 125 Hz update): scalar math, no array temporaries
        x, y, z = float(r[0]), float(r[1]), float(r[2])
        a = math.sqrt(x * x + y * y + z * z)
        if a < 1e-12:
            return np.array([1.0, 0.5 * x, 0.5 * y, 0.5 * z])
        s = math.sin(0.5 * a) / a
        return np.array([math.cos(0.5 * a), s * x, s * y, s * z])
    ang = np.sqrt((r * r).sum(-1, keepdims=True))
    small = ang < 1e-12
    safe = np.where(small, 1.0, ang)
    s = np.where(small, 0.5, np.sin(0.5 * ang) / safe)
    c = np.where(small, 1.0, np.cos(0.5 * ang))
    return np.concatenate((c, s * r), axis=-1)


# ------------------------------------------------------------------------------------------ matrices
def quat_to_matrix(q: object) -> np.ndarray:
    """Rotation matrix ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (the expressions of
    ``mju_quat2Mat``; active: ``v' = R v``)."""
    q = _q(q, "q")
    if q.ndim == 1:  # one quaternion (the peg's safety envelope at 125 Hz): scalar math, same expressions
        w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    else:
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    q00, q01, q02, q03 = w * w, w * x, w * y, w * z
    q11, q12, q13 = x * x, x * y, x * z
    q22, q23, q33 = y * y, y * z, z * z
    if q.ndim == 1:
        return np.array(
            [
                [q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02)],
                [2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01)],
                [2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33],
            ]
        )
    m = np.stack(
        (
            q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02),
            2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01),
            2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33,
        ),
        axis=-1,
    )  # fmt: skip
    return m.reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(rot: object) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of rotation matrices ``(..., 3, 3) -> (..., 4)`` (Shepperd: the
    best-conditioned of the four formulas per matrix, as the torch version)."""
    r = np.asarray(rot, dtype=np.float64)
    if r.shape[-2:] != (3, 3):
        raise ValueError(f"rot must have shape (..., 3, 3), got {r.shape}")
    m00, m01, m02 = r[..., 0, 0], r[..., 0, 1], r[..., 0, 2]
    m10, m11, m12 = r[..., 1, 0], r[..., 1, 1], r[..., 1, 2]
    m20, m21, m22 = r[..., 2, 0], r[..., 2, 1], r[..., 2, 2]
    sq = np.stack(
        (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22), axis=-1
    )
    qa = np.sqrt(np.maximum(sq, 1e-12))
    cand = np.stack(
        (
            np.stack((qa[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01), -1),
            np.stack((m21 - m12, qa[..., 1] ** 2, m10 + m01, m02 + m20), -1),
            np.stack((m02 - m20, m10 + m01, qa[..., 2] ** 2, m12 + m21), -1),
            np.stack((m10 - m01, m20 + m02, m21 + m12, qa[..., 3] ** 2), -1),
        ),
        axis=-2,
    ) / (2.0 * np.maximum(qa, 0.1)[..., :, None])
    best = qa.argmax(-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    lead = np.take_along_axis(q, np.abs(q).argmax(-1)[..., None], axis=-1)
    flip = (q[..., :1] < 0) | ((q[..., :1] == 0) & (lead < 0))
    return np.where(flip, -q, q)


# ---------------------------------------------------------------------------------- log, slerp
def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # single vectors: numpy's 1-D dot (what the sim used before this module); batches: elementwise
    return a @ b if a.ndim == 1 and b.ndim == 1 else (a * b).sum(-1)


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v) if v.ndim == 1 else np.linalg.norm(v, axis=-1)


def rotation_error(q_d: object, q: object, full_angle: bool = True) -> np.ndarray:
    """Orientation error ``log(q_d * conj(q))`` in world axes on the shortest path, ``(..., 3)``.

    ``q_d`` is negated where ``q_d . q < 0`` (double cover) before the log; the log is
    ``atan2(|v|, w) v / |v|`` of ``(w, v) = q_d * conj(q)``, and ``v`` itself below ``|v| < 1e-12``.

    :param full_angle: True -> the rotation vector ``axis * theta`` (``= 2 log``, a rotational
        stiffness then acts on the full angle [Nm/rad]); False -> seed 000 eq. 5's half-angle log
        ``axis * theta / 2``.
    """
    qd, q = _q(q_d, "q_d"), _q(q, "q")
    qd = np.where((_dot(qd, q) < 0.0)[..., None], -qd, qd)
    dv, v = qd[..., 1:], q[..., 1:]
    w = qd[..., 0] * q[..., 0] + _dot(dv, v)
    e = q[..., :1] * dv - qd[..., :1] * v - np.cross(dv, v)
    n = _norm(e)
    scale = 2.0 if full_angle else 1.0
    small = np.asarray(n < 1e-12)[..., None]
    safe = np.where(small, 1.0, np.asarray(n)[..., None])
    return np.where(small, scale * e, (scale * np.arctan2(n, w))[..., None] * e / safe)


def quat_slerp(q0: object, q1: object, s: object) -> np.ndarray:
    """Spherical linear interpolation ``q0 -> q1`` at ``s`` ``(...)`` on the short arc (``q1`` flipped
    where ``q0 . q1 < 0``), normalised lerp where ``sin theta < 1e-6``; ``(..., 4)`` unit quaternions
    (as :func:`lfd_torch.geometry.quaternion.quat_slerp`)."""
    q0, q1 = _q(q0, "q0"), _q(q1, "q1")
    w = np.asarray(s, dtype=np.float64)[..., None]
    dot = (q0 * q1).sum(-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    theta = np.arccos(np.minimum(np.abs(dot), 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-6
    safe = np.where(near, 1.0, sin_t)
    a = np.where(near, 1 - w, np.sin((1 - w) * theta) / safe)
    b = np.where(near, w, np.sin(w * theta) / safe)
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
