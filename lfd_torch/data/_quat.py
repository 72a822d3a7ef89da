"""Minimal unit-quaternion helpers used by the data layer (w, x, y, z convention).

Kept private and small on purpose: :mod:`lfd_torch.geometry` is the project's quaternion library; the data
layer only needs rotation matrices, products, sign alignment and slerp, and must not depend on a module
that is written in parallel.
"""

from __future__ import annotations

import torch
from torch import Tensor


def quat_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices of unit quaternions.

    :param q: ``(..., 4)`` quaternions ``(w, x, y, z)``; normalised here.
    :return: ``(..., 3, 3)`` rotation matrices ``R`` with ``R @ v`` rotating ``v`` by ``q``.
    """
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    r = torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    )
    return r.reshape(*q.shape[:-1], 3, 3)


def quat_conjugate(q: Tensor) -> Tensor:
    """Conjugate ``(w, -x, -y, -z)`` of ``(..., 4)`` quaternions (the inverse for unit ones)."""
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_multiply(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a * b`` of broadcastable ``(..., 4)`` quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def align_hemisphere(q: Tensor) -> Tensor:
    """Flip signs along a sequence so consecutive quaternions have a non-negative dot product.

    :param q: ``(T, 4)`` quaternions.
    :return: ``(T, 4)`` quaternions, ``q[0]`` unchanged, every later one ``±q[t]`` with
        ``<q[t-1], q[t]> >= 0``. Each one represents the same rotation as its input.
    """
    if q.shape[0] < 2:
        return q.clone()
    dots = (q[1:] * q[:-1]).sum(-1)
    flips = torch.cat([torch.zeros(1, dtype=torch.long, device=q.device), (dots < 0).long()])
    sign = 1.0 - 2.0 * (torch.cumsum(flips, 0) % 2).to(q.dtype)
    return q * sign[:, None]


def slerp(q0: Tensor, q1: Tensor, w: Tensor) -> Tensor:
    """Spherical linear interpolation between broadcastable ``(..., 4)`` unit quaternions.

    Takes the short arc (``q1`` is sign-flipped where ``<q0, q1> < 0``) and falls back to normalised
    linear interpolation where the quaternions are nearly equal.

    :param w: ``(...)`` interpolation weights in ``[0, 1]``; ``0`` gives ``q0``.
    """
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    w = w.unsqueeze(-1)
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    near = sin_theta < 1e-6
    safe_sin = torch.where(near, torch.ones_like(sin_theta), sin_theta)
    a = torch.where(near, 1 - w, torch.sin((1 - w) * theta) / safe_sin)
    b = torch.where(near, w, torch.sin(w * theta) / safe_sin)
    out = a * q0 + b * q1
    return out / out.norm(dim=-1, keepdim=True)
