r"""Unit quaternions on :math:`S^3`: products, log / exp maps at an auxiliary quaternion, averaging.

Conventions (one set, used everywhere in ``lfd_torch``):

* **Component order** ``(w, x, y, z)`` (scalar first, as in seed 000 sec. 2.2.2 and MuJoCo). Libraries
  that store ``(x, y, z, w)`` (scipy, roma) are converted in exactly one place: :func:`quat_to_xyzw` /
  :func:`quat_from_xyzw`.
* **Hamilton product** ``p * q`` (:func:`quat_mul`); a unit quaternion ``q`` rotates a vector ``v`` as
  ``q * (0, v) * conj(q)``, so :func:`quat_to_matrix` gives the active rotation matrix and
  ``quat_mul(q_b, q_a)`` applies ``q_a`` first.
* **Half-angle log / exp** (seed 000 eq. 5-6): for ``q = (cos(theta/2), sin(theta/2) n)``,
  ``quat_log(q) = arccos(q_w) u/||u|| = (theta / 2) n`` -- the arccos *without* the factor 2, so
  ``||log q|| = theta / 2`` lies in ``[0, pi/2]``. :func:`quat_to_rotvec` (``= 2 log``) gives the usual
  rotation vector. The log is computed as ``atan2(||u||, w) u / ||u||`` with a series expansion for
  ``||u|| -> 0``, so values and gradients are finite at and near the identity.
* **Shortest path / double cover**: ``q`` and ``-q`` are the same rotation. Every log first flips its
  argument into the hemisphere ``w >= 0`` (the rotation of angle ``<= pi``), so
  ``quat_log(q) == quat_log(-q)``; :func:`quat_exp` inverts it on the open ball ``||eta|| < pi/2`` and
  returns the ``w >= 0`` representative there. At exactly ``theta = pi`` (``w = 0``) the log is
  discontinuous, as on any chart.
* **Two tangent forms at an auxiliary quaternion** ``q_a`` (:func:`log_map` / :func:`exp_map`):
  ``form="world"`` -- the paper's ``eta = log(q * conj(q_a))``, ``q = exp(eta) * q_a`` (seed 000
  eq. 5-7); ``eta`` is expressed on *world* axes, so if the goal orientation ``q_a`` rotates, the
  learned ``eta`` does not rotate with it. ``form="frame"`` -- ``eta = log(conj(q_a) * q)``,
  ``q = q_a * exp(eta)``; ``eta`` is expressed on the axes of the frame ``q_a`` and generalises to
  rotated goals. Both agree when ``q_a`` is the identity.
* **Non-unit input policy**: functions that need unit quaternions (log maps, matrices, averaging,
  frames) raise ``ValueError`` when ``| ||q|| - 1 | > 1e-4`` (naming the count, the worst error and the
  expected shape); they never normalise silently. Call :func:`quat_normalize` yourself. Inside the
  tolerance the results are those of ``q / ||q||`` (the atan2 log and the matrix formula are
  scale-invariant). ``validate=False`` skips the checks (and their host sync) in hot loops.
* **Chordal mean** (seed 000 eq. 9): the leading eigenvector of ``sum_i w_i q_i q_i^T``; it maximises
  ``sum_i w_i (q_i . p)^2`` over unit ``p`` and is insensitive to the signs of the inputs. The sign of
  the result is fixed to ``w >= 0`` (ties at ``w = 0``: largest-magnitude component positive) or to
  the hemisphere of ``ref`` when given.

All functions take leading batch dimensions, keep the device and dtype of their inputs (float32 and
float64), broadcast where the shapes allow, and are differentiable.
"""

from __future__ import annotations

from typing import Literal

import torch

from lfd_torch.geometry._checks import (
    ArrayLike,
    as_tensor,
    check_finite,
    check_last_dims,
    check_quat,
)

TangentForm = Literal["world", "frame"]

# Below this squared norm of the vector part (resp. of eta) the log (resp. exp) uses its series.
_SERIES_SQ = 1e-6

__all__ = [
    "TangentForm",
    "axis_angle_to_quat",
    "exp_map",
    "log_map",
    "matrix_to_quat",
    "quat_align",
    "quat_angle",
    "quat_canonical",
    "quat_conj",
    "quat_exp",
    "quat_from_xyzw",
    "quat_identity",
    "quat_left_matrix",
    "quat_log",
    "quat_make_continuous",
    "quat_mean",
    "quat_mul",
    "quat_normalize",
    "quat_right_matrix",
    "quat_rotate",
    "quat_slerp",
    "quat_to_matrix",
    "quat_to_rotvec",
    "quat_to_xyzw",
    "random_quat",
    "rotation_error",
    "rotvec_to_quat",
]


# --------------------------------------------------------------------------------------------------
# basic algebra
# --------------------------------------------------------------------------------------------------


def quat_identity(
    *shape: int, dtype: torch.dtype | None = None, device: torch.device | str | None = None
) -> torch.Tensor:
    """Identity quaternions ``(1, 0, 0, 0)`` of shape ``(*shape, 4)``."""
    q = torch.zeros(*shape, 4, dtype=dtype, device=device)
    q[..., 0] = 1.0
    return q


def random_quat(
    *shape: int,
    generator: torch.Generator | None = None,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """Uniformly distributed unit quaternions of shape ``(*shape, 4)`` (normalised Gaussians)."""
    g = torch.randn(*shape, 4, generator=generator, dtype=dtype, device=device)
    # A Gaussian 4-vector has norm < 1e-6 with probability ~1e-24; clamp all the same.
    return g / torch.linalg.vector_norm(g, dim=-1, keepdim=True).clamp_min(1e-12)


def quat_mul(p: ArrayLike, q: ArrayLike) -> torch.Tensor:
    """Hamilton product ``p * q`` of quaternions in ``(w, x, y, z)`` order.

    :param p: ``(..., 4)``.
    :param q: ``(..., 4)``, broadcastable against ``p``.
    :return: ``(..., 4)``, the broadcast shape. No unit-norm requirement.
    """
    p = as_tensor(p, "p")
    q = as_tensor(q, "q", like=p)
    check_last_dims(p, "p", (4,), "(..., 4) with components (w, x, y, z)")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    pw, px, py, pz = p.unbind(-1)
    qw, qx, qy, qz = q.unbind(-1)
    return torch.stack(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        dim=-1,
    )


def quat_conj(q: ArrayLike) -> torch.Tensor:
    """Quaternion conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion. ``(..., 4)``."""
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_normalize(q: ArrayLike, eps: float = 1e-12) -> torch.Tensor:
    """Project quaternions onto :math:`S^3`: ``q / ||q||``.

    This is the only place where ``lfd_torch`` normalises (the other functions reject non-unit input).

    :param q: ``(..., 4)``; finite, each of norm ``> eps``.
    :raises ValueError: on NaN / inf or on a (near-)zero quaternion, which has no direction.
    """
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    check_finite(q, "q")
    n = torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    if n.numel() and bool((n <= eps).any()):
        raise ValueError(
            f"q holds {int((n <= eps).sum())} quaternion(s) of norm <= {eps:g}; they cannot be normalised"
        )
    return q / n


def quat_canonical(q: ArrayLike) -> torch.Tensor:
    """The representative of ``+-q`` with ``w >= 0`` (``w == 0``: largest-magnitude component > 0).

    :param q: ``(..., 4)``. :return: ``(..., 4)``.
    """
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    w = q[..., :1]
    lead = q.gather(-1, q.abs().argmax(dim=-1, keepdim=True))
    flip = (w < 0) | ((w == 0) & (lead < 0))
    return torch.where(flip, -q, q)


def quat_align(q: ArrayLike, ref: ArrayLike) -> torch.Tensor:
    """Flip each ``q`` into the hemisphere of ``ref`` (``q . ref >= 0``), fixing the double cover.

    :param q: ``(..., 4)``.
    :param ref: ``(..., 4)`` broadcastable against ``q`` (e.g. ``(4,)`` for one reference).
    :return: ``(..., 4)`` with ``sum(q * ref, -1) >= 0``; the rotations are unchanged.
    """
    q = as_tensor(q, "q")
    ref = as_tensor(ref, "ref", like=q)
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    check_last_dims(ref, "ref", (4,), "(..., 4) with components (w, x, y, z)")
    d = (q * ref).sum(-1, keepdim=True)
    return torch.where(d < 0, -q, q)


def quat_make_continuous(q: ArrayLike, dim: int = -2) -> torch.Tensor:
    """Make a quaternion sequence sign-continuous: ``q_t . q_{t-1} >= 0`` along ``dim``.

    Use this on recorded orientation trajectories before resampling or fitting: sensors may return
    ``-q`` at arbitrary steps. The first element keeps its sign; vectorised with a cumulative product
    of sign flips.

    :param q: ``(..., T, ...)`` quaternions with components on the last dimension.
    :param dim: the time dimension (not the last one).
    """
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., T, 4) with components (w, x, y, z)")
    d = dim % q.ndim
    if d == q.ndim - 1:
        raise ValueError("dim must be a time dimension, not the component dimension (-1)")
    n = q.shape[d]
    if n < 2:
        return q
    dots = (q.narrow(d, 1, n - 1) * q.narrow(d, 0, n - 1)).sum(-1, keepdim=True)
    signs = torch.where(dots < 0, -1.0, 1.0).to(q.dtype)
    flips = torch.cat((torch.ones_like(signs.narrow(d, 0, 1)), torch.cumprod(signs, dim=d)), dim=d)
    return q * flips


# --------------------------------------------------------------------------------------------------
# log / exp (seed 000 eq. 5-7)
# --------------------------------------------------------------------------------------------------


def quat_log(q: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    r"""Half-angle logarithm at the identity, seed 000 eq. 5, on the shortest path.

    ``eta = arccos(w) u / ||u||`` with ``(w, u)`` taken in the hemisphere ``w >= 0``, computed as
    ``atan2(||u||, w) u / ||u||`` (equal to the arccos form on :math:`S^3`) and, for
    ``||u||^2 < 1e-6``, as the series ``(1/w)(1 - r/3 + r^2/5 - r^3/7) u`` with ``r = ||u||^2 / w^2``.
    ``||eta|| = theta / 2`` is half the rotation angle (see the module notes).

    :param q: ``(..., 4)`` unit quaternions ``(w, x, y, z)``.
    :param validate: check shape, finiteness and unit norm (host sync); off for hot loops.
    :return: ``eta``, ``(..., 3)`` with ``||eta|| <= pi/2``.
    """
    q = check_quat(q, "q") if validate else as_tensor(q, "q")
    if not validate:
        check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    q = torch.where(q[..., :1] < 0, -q, q)  # shortest path: w >= 0
    w = q[..., :1]
    u = q[..., 1:]
    s2 = (u * u).sum(-1, keepdim=True)
    small = s2 < _SERIES_SQ
    # series branch (w ~ 1 there); guard w in the unused lanes so no inf / NaN reaches the gradient
    w_s = torch.where(small, w, torch.ones_like(w))
    r = s2 / (w_s * w_s)
    f_series = (1.0 - r * (1.0 / 3.0 - r * (1.0 / 5.0 - r / 7.0))) / w_s
    # atan2 branch with a safe norm in the unused lanes (sqrt'(0) is infinite)
    s = torch.sqrt(torch.where(small, torch.ones_like(s2), s2))
    f_atan = torch.atan2(s, w) / s
    return torch.where(small, f_series, f_atan) * u


def quat_exp(eta: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    r"""Half-angle exponential at the identity, seed 000 eq. 6: ``(cos||eta||, sin||eta|| eta/||eta||)``.

    Series expansions of ``cos`` and ``sin(x)/x`` below ``||eta||^2 < 1e-6`` keep gradients finite at
    ``eta = 0``. Inverse of :func:`quat_log` on ``||eta|| < pi/2``.

    :param eta: ``(..., 3)`` tangent vectors (half rotation vectors).
    :return: ``(..., 4)`` unit quaternions.
    """
    eta = as_tensor(eta, "eta")
    check_last_dims(eta, "eta", (3,), "(..., 3)")
    if validate:
        check_finite(eta, "eta")
    t2 = (eta * eta).sum(-1, keepdim=True)
    small = t2 < _SERIES_SQ
    t = torch.sqrt(torch.where(small, torch.ones_like(t2), t2))
    cos_s = 1.0 - t2 * (1.0 / 2.0 - t2 * (1.0 / 24.0 - t2 / 720.0))
    sinc_s = 1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 / 5040.0))
    c = torch.where(small, cos_s, torch.cos(t))
    sc = torch.where(small, sinc_s, torch.sin(t) / t)
    return torch.cat((c, sc * eta), dim=-1)


def quat_to_rotvec(q: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Rotation vector ``theta * n`` (full angle, ``= 2 quat_log(q)``), ``(..., 4) -> (..., 3)``."""
    return 2.0 * quat_log(q, validate=validate)


def rotvec_to_quat(rotvec: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Unit quaternion of a rotation vector ``theta * n`` (``= quat_exp(rotvec / 2)``)."""
    return quat_exp(as_tensor(rotvec, "rotvec") / 2.0, validate=validate)


def axis_angle_to_quat(axis: ArrayLike, angle: ArrayLike) -> torch.Tensor:
    """Unit quaternion of a rotation by ``angle`` [rad] ``(...)`` about ``axis`` ``(..., 3)``
    (normalised here): ``(cos(angle / 2), sin(angle / 2) axis / |axis|)``, ``(..., 4)``."""
    axis = as_tensor(axis, "axis")
    check_last_dims(axis, "axis", (3,), "(..., 3)")
    angle = as_tensor(angle, "angle", like=axis)
    n = axis.norm(dim=-1, keepdim=True)
    if n.numel() and bool((n <= 0).any()):
        raise ValueError("axis must be non-zero (a rotation needs a direction)")
    half = angle[..., None] / 2
    c, s = torch.cos(half), torch.sin(half)
    v = s * (axis / n)
    return torch.cat((c.expand(*v.shape[:-1], 1), v), dim=-1)


def _check_form(form: str) -> None:
    if form not in ("world", "frame"):
        raise ValueError(
            f"form must be 'world' (log(q * conj(q_a))) or 'frame' (log(conj(q_a) * q)), got {form!r}"
        )


def log_map(
    q: ArrayLike,
    q_a: ArrayLike | None = None,
    *,
    form: TangentForm = "world",
    validate: bool = True,
) -> torch.Tensor:
    r"""Logarithmic map :math:`S^3 \to T_{q_a} S^3` at an auxiliary quaternion, seed 000 eq. 5.

    * ``form="world"`` (the paper's): ``eta = log(q * conj(q_a))`` -- world axes.
    * ``form="frame"``: ``eta = log(conj(q_a) * q)`` -- axes of the frame ``q_a``; use it when the goal
      orientation changes between demonstrations and reproduction.

    The relative quaternion is put on the shortest path (``w >= 0``) before the log, so the result does
    not depend on the signs of ``q`` or ``q_a``.

    :param q: ``(..., 4)`` unit quaternions.
    :param q_a: ``(..., 4)`` unit quaternion(s), broadcastable against ``q``; ``None`` = identity.
    :return: ``(..., 3)``, ``||eta|| = half the angle between q and q_a``.
    """
    _check_form(form)
    q = check_quat(q, "q") if validate else as_tensor(q, "q")
    if q_a is None:
        return quat_log(q, validate=False)
    q_a = check_quat(q_a, "q_a", like=q) if validate else as_tensor(q_a, "q_a", like=q)
    rel = quat_mul(q, quat_conj(q_a)) if form == "world" else quat_mul(quat_conj(q_a), q)
    return quat_log(rel, validate=False)


def exp_map(
    eta: ArrayLike,
    q_a: ArrayLike | None = None,
    *,
    form: TangentForm = "world",
    validate: bool = True,
) -> torch.Tensor:
    r"""Exponential map :math:`T_{q_a} S^3 \to S^3`, seed 000 eq. 6-7; inverse of :func:`log_map`.

    ``form="world"``: ``q = exp(eta) * q_a`` (eq. 7); ``form="frame"``: ``q = q_a * exp(eta)``.

    :param eta: ``(..., 3)``.
    :param q_a: ``(..., 4)`` unit quaternion(s) broadcastable against ``eta[..., :1]``; ``None`` = identity.
    :return: ``(..., 4)`` unit quaternions (in the hemisphere of ``q_a`` when ``||eta|| < pi/2``).
    """
    _check_form(form)
    e = quat_exp(eta, validate=validate)
    if q_a is None:
        return e
    q_a = check_quat(q_a, "q_a", like=e) if validate else as_tensor(q_a, "q_a", like=e)
    return quat_mul(e, q_a) if form == "world" else quat_mul(q_a, e)


def rotation_error(q_d: ArrayLike, q: ArrayLike, full_angle: bool = True) -> torch.Tensor:
    """Orientation error ``log(q_d * conj(q))`` in world axes on the shortest path, ``(..., 3)``.

    ``q_d`` is negated where ``q_d . q < 0`` before the log; ``full_angle`` -> the rotation vector
    (``= 2 log``, the controllers' convention), else the half-angle log of seed 000 eq. 5. The torch
    twin of :func:`lfd_torch.geometry.quat_np.rotation_error` (batched, differentiable away from 0).

    :param q_d: ``(..., 4)``; :param q: ``(..., 4)`` broadcastable. No unit-norm check.
    """
    q_d = as_tensor(q_d, "q_d")
    q = as_tensor(q, "q", like=q_d)
    check_last_dims(q_d, "q_d", (4,), "(..., 4) with components (w, x, y, z)")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    dot = (q_d * q).sum(-1, keepdim=True)
    qd = torch.where(dot < 0, -q_d, q_d)
    w1, v1 = qd[..., :1], qd[..., 1:]
    w2, v2 = q[..., :1], q[..., 1:]
    w = w1 * w2 + (v1 * v2).sum(-1, keepdim=True)
    v = w2 * v1 - w1 * v2 - torch.linalg.cross(v1, v2, dim=-1)
    n = v.norm(dim=-1, keepdim=True)
    scale = 2.0 if full_angle else 1.0
    safe = n.clamp_min(1e-12)
    f = torch.where(n > 1e-12, scale * torch.atan2(n, w) / safe, torch.full_like(n, scale))
    return f * v


def quat_angle(p: ArrayLike, q: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Geodesic rotation angle between ``p`` and ``q`` in ``[0, pi]`` (sign-insensitive). ``(...,)``."""
    p = check_quat(p, "p") if validate else as_tensor(p, "p")
    q = check_quat(q, "q", like=p) if validate else as_tensor(q, "q", like=p)
    rel = quat_mul(p, quat_conj(q))
    return 2.0 * torch.atan2(torch.linalg.vector_norm(rel[..., 1:], dim=-1), rel[..., 0].abs())


# --------------------------------------------------------------------------------------------------
# matrices
# --------------------------------------------------------------------------------------------------


def quat_slerp(q0: ArrayLike, q1: ArrayLike, w: ArrayLike) -> torch.Tensor:
    """Spherical linear interpolation between broadcastable ``(..., 4)`` unit quaternions.

    Takes the short arc (``q1`` is sign-flipped where ``q0 . q1 < 0``) and falls back to normalised
    linear interpolation where the two are nearly equal (``sin theta < 1e-6``).

    :param w: ``(...)`` interpolation weights in ``[0, 1]``; ``0`` gives ``q0``, ``1`` gives ``+-q1``.
    :return: ``(..., 4)`` unit quaternions.
    """
    q0 = as_tensor(q0, "q0")
    q1 = as_tensor(q1, "q1", like=q0)
    w = as_tensor(w, "w", like=q0).unsqueeze(-1)
    check_last_dims(q0, "q0", (4,), "(..., 4) with components (w, x, y, z)")
    check_last_dims(q1, "q1", (4,), "(..., 4) with components (w, x, y, z)")
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    near = sin_theta < 1e-6
    safe_sin = torch.where(near, torch.ones_like(sin_theta), sin_theta)
    a = torch.where(near, 1 - w, torch.sin((1 - w) * theta) / safe_sin)
    b = torch.where(near, w, torch.sin(w * theta) / safe_sin)
    out = a * q0 + b * q1
    return out / out.norm(dim=-1, keepdim=True)


def quat_to_matrix(q: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Rotation matrix of a unit quaternion, ``(..., 4) -> (..., 3, 3)`` (active: ``v' = R v``)."""
    q = check_quat(q, "q") if validate else as_tensor(q, "q")
    w, x, y, z = q.unbind(-1)
    s = 2.0 / (q * q).sum(-1)  # = 2 for unit q; makes the formula scale-invariant
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    rows = (
        torch.stack((1 - yy - zz, xy - wz, xz + wy), -1),
        torch.stack((xy + wz, 1 - xx - zz, yz - wx), -1),
        torch.stack((xz - wy, yz + wx, 1 - xx - yy), -1),
    )
    return torch.stack(rows, dim=-2)


def _check_rotation(R: torch.Tensor, name: str, atol: float = 1e-4) -> None:
    check_last_dims(R, name, (3, 3), "(..., 3, 3)")
    check_finite(R, name)
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    orth = (R @ R.transpose(-1, -2) - eye).abs().amax(dim=(-1, -2))
    det = torch.linalg.det(R)
    if orth.numel() and bool(((orth > atol) | (det <= 0)).any()):
        raise ValueError(
            f"{name} must hold rotation matrices of shape (..., 3, 3) (R R^T = I within {atol:g}, det = +1); "
            f"worst |R R^T - I| = {float(orth.max()):.3g}, min det = {float(det.min()):.3g}"
        )


def matrix_to_quat(R: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Unit quaternion ``(w >= 0)`` of a rotation matrix, ``(..., 3, 3) -> (..., 4)``.

    Branch-free Shepperd method: the four candidate formulas are evaluated and, per matrix, the one
    with the largest (best-conditioned) denominator is kept; gradients stay finite.
    """
    R = as_tensor(R, "R")
    if validate:
        _check_rotation(R, "R")
    else:
        check_last_dims(R, "R", (3, 3), "(..., 3, 3)")
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    sq = torch.stack(
        (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22), dim=-1
    )
    q_abs = torch.sqrt(sq.clamp_min(1e-12))  # 4|q_i|^2 -> 2|q_i|; clamp keeps sqrt' finite
    cand = torch.stack(
        (
            torch.stack((q_abs[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01), -1),
            torch.stack((m21 - m12, q_abs[..., 1] ** 2, m10 + m01, m02 + m20), -1),
            torch.stack((m02 - m20, m10 + m01, q_abs[..., 2] ** 2, m12 + m21), -1),
            torch.stack((m10 - m01, m20 + m02, m21 + m12, q_abs[..., 3] ** 2), -1),
        ),
        dim=-2,
    )  # row i = 4 q_i * q
    cand = cand / (2.0 * q_abs[..., :, None].clamp_min(0.1))
    best = q_abs.argmax(dim=-1)
    idx = best[..., None, None].expand(*best.shape, 1, 4)
    q = cand.gather(-2, idx).squeeze(-2)
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    return quat_canonical(q)


def quat_rotate(q: ArrayLike, v: ArrayLike, *, validate: bool = True) -> torch.Tensor:
    """Rotate vectors: ``q * (0, v) * conj(q)``; ``q (..., 4)``, ``v (..., 3)`` broadcast -> ``(..., 3)``."""
    q = check_quat(q, "q") if validate else as_tensor(q, "q")
    v = as_tensor(v, "v", like=q)
    check_last_dims(v, "v", (3,), "(..., 3)")
    batch = torch.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    q = q.expand(*batch, 4)
    v = v.expand(*batch, 3)
    u = q[..., 1:]
    w = q[..., :1]
    uv = torch.linalg.cross(u, v, dim=-1)
    return v + 2.0 * (w * uv + torch.linalg.cross(u, uv, dim=-1))


def quat_left_matrix(q: ArrayLike) -> torch.Tensor:
    """Left-multiplication matrix ``L(q)`` with ``q * p = L(q) p``; ``(..., 4) -> (..., 4, 4)``.

    For unit ``q`` it is orthogonal and ``L(q)^{-1} = L(q)^T = L(conj(q))``; it is the quaternion-matrix
    task parameter of seed 004 eq. 4 (``L(q_j)^{-1} q = conj(q_j) * q``: orientation seen from frame j).
    """
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            torch.stack((w, -x, -y, -z), -1),
            torch.stack((x, w, -z, y), -1),
            torch.stack((y, z, w, -x), -1),
            torch.stack((z, -y, x, w), -1),
        ),
        dim=-2,
    )


def quat_right_matrix(q: ArrayLike) -> torch.Tensor:
    """Right-multiplication matrix ``R(q)`` with ``p * q = R(q) p``; ``(..., 4) -> (..., 4, 4)``.

    ``R(q_j)^{-1} p = p * conj(q_j)``: the world-axes relative orientation (the paper's eq. 5 form).
    """
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            torch.stack((w, -x, -y, -z), -1),
            torch.stack((x, w, z, -y), -1),
            torch.stack((y, -z, w, x), -1),
            torch.stack((z, y, -x, w), -1),
        ),
        dim=-2,
    )


# --------------------------------------------------------------------------------------------------
# averaging (seed 000 eq. 9)
# --------------------------------------------------------------------------------------------------


def quat_mean(
    q: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    dim: int = -2,
    ref: ArrayLike | None = None,
    validate: bool = True,
) -> torch.Tensor:
    r"""Chordal mean of unit quaternions, seed 000 eq. 9: leading eigenvector of ``sum_i w_i q_i q_i^T``.

    The result maximises ``sum_i w_i (q_i . p)^2`` over unit ``p`` and does not depend on the signs of
    the ``q_i``. Its sign is fixed: ``w >= 0`` (see :func:`quat_canonical`), or the hemisphere of
    ``ref`` when given. Differentiable while the top eigenvalue is simple.

    :param q: ``(..., N, ...)`` unit quaternions, averaged over ``dim`` (default: the one before the
        components, i.e. ``(..., N, 4) -> (..., 4)``).
    :param weights: ``(..., N)`` non-negative weights (broadcast like ``q`` without its last dim).
    :param ref: optional ``(..., 4)`` reference for the sign.
    :return: ``(..., 4)``.
    """
    q = check_quat(q, "q") if validate else as_tensor(q, "q")
    d = dim % q.ndim
    if d == q.ndim - 1:
        raise ValueError("dim must index the quaternions, not their components (-1)")
    if q.shape[d] == 0:
        raise ValueError(f"q has no quaternions along dim {dim} (shape {tuple(q.shape)})")
    qm = q.movedim(d, -2)  # (..., N, 4)
    if weights is None:
        M = qm.transpose(-1, -2) @ qm
    else:
        w = as_tensor(weights, "weights", like=q)
        if validate:
            check_finite(w, "weights")
            if bool((w < 0).any()):
                raise ValueError("weights must be non-negative")
            if bool((w.sum(dim=d if w.ndim == q.ndim - 1 else -1) <= 0).any()):
                raise ValueError("weights must not all be zero (the mean would be undefined)")
        w = w.movedim(d, -1) if w.ndim == q.ndim - 1 else w
        M = (qm * w[..., :, None]).transpose(-1, -2) @ qm
    _, vecs = torch.linalg.eigh(M)  # ascending eigenvalues
    mean = vecs[..., :, -1]
    if ref is not None:
        return quat_align(mean, as_tensor(ref, "ref", like=mean))
    return quat_canonical(mean)


# --------------------------------------------------------------------------------------------------
# the one place for (x, y, z, w) libraries (scipy, roma)
# --------------------------------------------------------------------------------------------------


def quat_to_xyzw(q: ArrayLike) -> torch.Tensor:
    """``(w, x, y, z) -> (x, y, z, w)`` for scipy / roma; ``(..., 4)``."""
    q = as_tensor(q, "q")
    check_last_dims(q, "q", (4,), "(..., 4) with components (w, x, y, z)")
    return torch.cat((q[..., 1:], q[..., :1]), dim=-1)


def quat_from_xyzw(q_xyzw: ArrayLike) -> torch.Tensor:
    """``(x, y, z, w) -> (w, x, y, z)`` from scipy / roma; ``(..., 4)``."""
    q = as_tensor(q_xyzw, "q_xyzw")
    check_last_dims(q, "q_xyzw", (4,), "(..., 4) with components (x, y, z, w)")
    return torch.cat((q[..., 3:], q[..., :3]), dim=-1)
