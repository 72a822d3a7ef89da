r"""Task frames ``{A, b}`` and the projection of demonstrations into them (seed 000 eq. 2, seed 004 eq. 3-4).

A task frame acts on a data vector ``xi`` of dimension ``D`` made of blocks, in this order:

``[input block | position block (3) | quaternion block (4, optional)]``

* input block -- ``input="time"``: ``n_time`` time / phase entries with an identity block and ``b = 0``
  (seed 000 eq. 2, seed 004 eq. 4); ``input="position"``: a 3-D *query position* (seed 004 experiment
  2: the position of a moving object replaces time as the input of a time-invariant task), which the
  frame transforms like any position (``R_j``, ``o_j``) so that it is seen from frame ``j`` too;
  ``input=None``: no input block.
* position block -- ``A = R_j``, ``b = o_j``: ``x^{(j)} = R_j^T (x - o_j)``.
* quaternion block -- ``A = L(q_j)`` (left-multiplication matrix, seed 004 eq. 4), ``b = 0``:
  ``A^{-1} q = conj(q_j) * q``, the orientation *relative to frame j on frame axes* (the
  ``form="frame"`` tangent convention of :mod:`lfd_torch.geometry.quaternion`). ``quat_block="right"``
  uses ``R(q_j)`` instead: ``q * conj(q_j)``, world axes (the paper's eq. 5 form).

Frames may be fixed per demonstration, ``A (J, D, D)``, ``b (J, D)``, or vary per time step,
``A (J, N, D, D)``, ``b (J, N, D)`` (e.g. a moving object), with optional leading batch dimensions for
several demonstrations. The projection ``xi^{(j)} = A_j^{-1} (xi - b_j)`` uses linear solves, never an
explicit inverse, and is differentiable w.r.t. ``X``, ``A`` and ``b``.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import torch

from lfd_torch.geometry._checks import ArrayLike, as_tensor, check_finite, check_last_dims, check_quat
from lfd_torch.geometry.quaternion import (
    _check_rotation,
    quat_left_matrix,
    quat_right_matrix,
    quat_to_matrix,
)

__all__ = [
    "TaskFrames",
    "block_diag_frames",
    "frames_from_poses",
    "frames_to_world",
    "project_demos_to_frames",
    "project_to_frames",
]


class TaskFrames(NamedTuple):
    """Task parameters of ``J`` frames: ``A (..., J, [N,] D, D)`` and ``b (..., J, [N,] D)``."""

    A: torch.Tensor
    b: torch.Tensor


def block_diag_frames(*blocks: tuple[ArrayLike, ArrayLike]) -> TaskFrames:
    """Assemble block-diagonal frames from ``(A_k (..., d_k, d_k), b_k (..., d_k))`` blocks.

    The batch shapes of all blocks broadcast; the result has ``D = sum_k d_k``.
    """
    if not blocks:
        raise ValueError("block_diag_frames needs at least one (A, b) block")
    As: list[torch.Tensor] = []
    bs: list[torch.Tensor] = []
    first: torch.Tensor | None = None
    for k, (Ak, bk) in enumerate(blocks):
        Ak = as_tensor(Ak, f"block {k} A", like=first)
        first = Ak if first is None else first
        bk = as_tensor(bk, f"block {k} b", like=first)
        if Ak.ndim < 2 or Ak.shape[-1] != Ak.shape[-2]:
            raise ValueError(f"block {k} A must have shape (..., d, d), got {tuple(Ak.shape)}")
        if bk.shape[-1:] != Ak.shape[-1:]:
            raise ValueError(f"block {k} b must have shape (..., {Ak.shape[-1]}), got {tuple(bk.shape)}")
        As.append(Ak)
        bs.append(bk)
    batch = torch.broadcast_shapes(*(a.shape[:-2] for a in As), *(b.shape[:-1] for b in bs))
    sizes = [a.shape[-1] for a in As]
    D = sum(sizes)
    assert first is not None
    A = first.new_zeros(*batch, D, D)
    off = 0
    for a, d in zip(As, sizes, strict=True):
        A[..., off : off + d, off : off + d] = a
        off += d
    b = torch.cat([bb.expand(*batch, bb.shape[-1]) for bb in bs], dim=-1)
    return TaskFrames(A, b)


def frames_from_poses(
    position: ArrayLike,
    orientation: ArrayLike | None = None,
    *,
    input: Literal["time", "position"] | None = "time",
    n_time: int = 1,
    with_quaternion: bool = False,
    quat_block: Literal["left", "right"] = "left",
) -> TaskFrames:
    r"""Build task frames ``{A, b}`` from frame poses (seed 000 eq. 2, seed 004 eq. 4).

    :param position: ``(..., 3)`` frame origins ``o_j`` in the world, e.g. ``(J, 3)`` per demo or
        ``(J, N, 3)`` per step.
    :param orientation: ``(..., 4)`` unit quaternions ``(w, x, y, z)`` or ``(..., 3, 3)`` rotation
        matrices of the frames; ``None`` = identity. Batch shape broadcast with ``position``.
    :param input: ``"time"`` (identity block of size ``n_time``), ``"position"`` (a 3-D query position,
        transformed by the frame like a position) or ``None`` (no input block).
    :param n_time: size of the time block when ``input="time"``.
    :param with_quaternion: append the 4x4 quaternion-matrix block (needs quaternion orientations or
        converts matrices to quaternions).
    :param quat_block: ``"left"`` -> ``L(q_j)`` (frame-relative orientation ``conj(q_j) * q``),
        ``"right"`` -> ``R(q_j)`` (world-axes ``q * conj(q_j)``).
    :return: :class:`TaskFrames` with ``A (..., D, D)`` and ``b (..., D)``,
        ``D = (n_time | 3 | 0) + 3 + (4 if with_quaternion)``.
    """
    from lfd_torch.geometry.quaternion import matrix_to_quat

    p = as_tensor(position, "position")
    check_last_dims(p, "position", (3,), "(..., 3)")
    check_finite(p, "position")
    q: torch.Tensor | None = None
    if orientation is None:
        R = torch.eye(3, dtype=p.dtype, device=p.device).expand(*p.shape[:-1], 3, 3)
        if with_quaternion:
            q = torch.zeros(*p.shape[:-1], 4, dtype=p.dtype, device=p.device)
            q[..., 0] = 1.0
    else:
        o = as_tensor(orientation, "orientation", like=p)
        if o.shape[-1:] == (4,) and not (o.ndim >= 2 and o.shape[-2:] == (3, 3)):
            q = check_quat(o, "orientation")
            R = quat_to_matrix(q, validate=False)
        elif o.ndim >= 2 and o.shape[-2:] == (3, 3):
            _check_rotation(o, "orientation")
            R = o
            if with_quaternion:
                q = matrix_to_quat(o, validate=False)
        else:
            raise ValueError(
                "orientation must have shape (..., 4) (unit quaternions w, x, y, z) or (..., 3, 3) "
                f"(rotation matrices), got {tuple(o.shape)}"
            )
    blocks: list[tuple[torch.Tensor, torch.Tensor]] = []
    if input == "time":
        if n_time < 1:
            raise ValueError(f"n_time must be >= 1, got {n_time}")
        eye = torch.eye(n_time, dtype=p.dtype, device=p.device)
        blocks.append((eye, p.new_zeros(n_time)))
    elif input == "position":
        blocks.append((R, p))
    elif input is not None:
        raise ValueError(f"input must be 'time', 'position' or None, got {input!r}")
    blocks.append((R, p))
    if with_quaternion:
        assert q is not None
        if quat_block == "left":
            Q = quat_left_matrix(q)
        elif quat_block == "right":
            Q = quat_right_matrix(q)
        else:
            raise ValueError(f"quat_block must be 'left' or 'right', got {quat_block!r}")
        blocks.append((Q, p.new_zeros(4)))
    return block_diag_frames(*blocks)


def _check_frames(X: torch.Tensor, A: torch.Tensor, b: torch.Tensor) -> bool:
    """Validate shapes; return True for per-step frames."""
    if X.ndim < 2:
        raise ValueError(f"X must have shape (..., N, D), got {tuple(X.shape)}")
    N, D = X.shape[-2], X.shape[-1]
    if A.ndim == X.ndim + 1:
        per_step = False
        exp_A, exp_b = f"(..., J, {D}, {D})", f"(..., J, {D})"
        ok = A.shape[-2:] == (D, D) and b.ndim == A.ndim - 1 and b.shape[-1] == D
        ok = ok and b.shape[-2] == A.shape[-3]
    elif A.ndim == X.ndim + 2:
        per_step = True
        exp_A, exp_b = f"(..., J, {N}, {D}, {D})", f"(..., J, {N}, {D})"
        ok = A.shape[-3:] == (N, D, D) and b.ndim == A.ndim - 1 and b.shape[-2:] == (N, D)
        ok = ok and b.shape[-3] == A.shape[-4]
    else:
        raise ValueError(
            f"A must have shape (..., J, {D}, {D}) (fixed frames) or (..., J, {N}, {D}, {D}) (per-step "
            f"frames) for X of shape {tuple(X.shape)}, got {tuple(A.shape)}"
        )
    if not ok:
        raise ValueError(
            f"frames do not match the data X {tuple(X.shape)} (N={N}, D={D}): expected A {exp_A} and "
            f"b {exp_b}, got A {tuple(A.shape)} and b {tuple(b.shape)}"
        )
    return per_step


def _solve(A: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
    try:
        return torch.linalg.solve(A, rhs)
    except RuntimeError as err:  # torch.linalg.LinAlgError subclasses RuntimeError
        raise ValueError(f"a frame matrix A is singular and cannot be inverted: {err}") from err


def project_to_frames(X: ArrayLike, A: ArrayLike, b: ArrayLike) -> torch.Tensor:
    r"""Observe world data from ``J`` task frames: ``xi^{(j)} = A_j^{-1} (xi - b_j)`` (seed 000 sec. 2.2.1).

    Shapes (``...`` are optional batch dims, e.g. ``M`` demonstrations, broadcast between X and frames):

    * fixed frames: ``X (..., N, D)``, ``A (..., J, D, D)``, ``b (..., J, D)``;
    * per-step frames: ``X (..., N, D)``, ``A (..., J, N, D, D)``, ``b (..., J, N, D)``.

    Which case applies is decided by ``A.ndim - X.ndim`` (1 or 2).

    :return: ``(..., J, N, D)``; for ``X (N, D)`` that is the ``(J, N, D)`` input of ``TPGMM.fit``.
    :raises ValueError: shapes that do not match (naming the expected shapes), NaN / inf, singular A.
    """
    X = as_tensor(X, "X")
    A = as_tensor(A, "A", like=X)
    b = as_tensor(b, "b", like=X)
    per_step = _check_frames(X, A, b)
    for t, name in ((X, "X"), (A, "A"), (b, "b")):
        check_finite(t, name)
    if per_step:
        diff = X.unsqueeze(-3) - b  # (..., J, N, D)
        return _solve(A, diff.unsqueeze(-1)).squeeze(-1)
    diff = X.unsqueeze(-3) - b.unsqueeze(-2)  # (..., J, N, D)
    # one factorisation per frame: A_j Y^T = diff^T with N right-hand sides
    batch = torch.broadcast_shapes(A.shape[:-2], diff.shape[:-2])
    Y = _solve(A.expand(*batch, *A.shape[-2:]), diff.expand(*batch, *diff.shape[-2:]).transpose(-1, -2))
    return Y.transpose(-1, -2)


def frames_to_world(Y: ArrayLike, A: ArrayLike, b: ArrayLike) -> torch.Tensor:
    """Inverse of :func:`project_to_frames`: ``xi = A_j xi^{(j)} + b_j``.

    :param Y: ``(..., J, N, D)`` data seen from the frames.
    :param A: ``(..., J, D, D)`` or ``(..., J, N, D, D)``; ``b`` correspondingly.
    :return: ``(..., J, N, D)`` world-frame data (one copy per frame).
    """
    Y = as_tensor(Y, "Y")
    A = as_tensor(A, "A", like=Y)
    b = as_tensor(b, "b", like=Y)
    if Y.ndim < 3:
        raise ValueError(f"Y must have shape (..., J, N, D), got {tuple(Y.shape)}")
    per_step = _check_frames(Y[..., 0, :, :], A, b)
    if per_step:
        return (A @ Y.unsqueeze(-1)).squeeze(-1) + b
    return Y @ A.transpose(-1, -2) + b.unsqueeze(-2)


def project_demos_to_frames(X: ArrayLike, A: ArrayLike, b: ArrayLike) -> torch.Tensor:
    """Project ``M`` demonstrations with their own frames and stack them for ``TPGMM.fit``.

    :param X: ``(M, N, D)`` world-frame demonstrations (aligned / resampled to a common ``N``).
    :param A: ``(M, J, D, D)`` or ``(M, J, N, D, D)``; ``b``: ``(M, J, D)`` or ``(M, J, N, D)``.
    :return: ``(J, M * N, D)``, demonstration ``m`` at rows ``m * N : (m + 1) * N``.
    """
    X = as_tensor(X, "X")
    if X.ndim != 3:
        raise ValueError(f"X must have shape (M, N, D), got {tuple(X.shape)}")
    Y = project_to_frames(X, A, b)  # (M, J, N, D)
    M, J, N, D = Y.shape
    return Y.transpose(0, 1).reshape(J, M * N, D)
