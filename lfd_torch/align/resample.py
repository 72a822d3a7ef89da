"""Resampling of (batches of) trajectories to ``N`` points by linear interpolation (seed 001 sec. II-B:
"after DTW and by data re-sampling, all the aligned demonstrations share the same number of data N").

Samples are equally spaced over each sequence's index range (or over its time stamps when ``times`` is
given); batched over leading dimensions and over padded sequences of different ``lengths``, with no
Python loop over sequences or samples. Quaternion trajectories use :func:`resample_quaternions`
(sign-continuity first, then normalised linear interpolation).
"""

from __future__ import annotations

import torch

from lfd_torch.geometry._checks import ArrayLike, as_tensor, check_finite
from lfd_torch.geometry.quaternion import quat_make_continuous

__all__ = ["resample", "resample_quaternions"]


def resample(
    x: ArrayLike,
    n: int,
    *,
    lengths: ArrayLike | None = None,
    times: ArrayLike | None = None,
) -> torch.Tensor:
    r"""Linearly interpolate sequences ``x (..., T, D)`` onto ``n`` equally spaced points.

    :param x: ``(..., T, D)``; the time axis is the one before the features.
    :param n: number of output points (``>= 1``; ``n = 1`` gives the first sample).
    :param lengths: optional ``(...)`` valid lengths of padded sequences (each in ``[1, T]``); each
        sequence is resampled over its own ``[0, L - 1]``.
    :param times: optional ``(..., T)`` strictly increasing time stamps; output points are equally
        spaced in time between the first and the last (valid) stamp.
    :return: ``(..., n, D)``, same dtype / device; differentiable w.r.t. ``x`` (and ``times``).
    """
    x = as_tensor(x, "x")
    if x.ndim < 2 or x.shape[-2] == 0:
        raise ValueError(f"x must have shape (..., T, D) with T >= 1, got {tuple(x.shape)}")
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    check_finite(x, "x")
    T = x.shape[-2]
    batch = x.shape[:-2]
    dev, dt = x.device, x.dtype
    if lengths is None:
        L = torch.full(batch, T, device=dev, dtype=torch.long)
    else:
        L = torch.as_tensor(lengths, device=dev).long()
        if L.shape != batch:
            raise ValueError(
                f"lengths must have shape {tuple(batch)} for x of shape {tuple(x.shape)}, "
                f"got {tuple(L.shape)}"
            )
        if L.numel() and bool(((L < 1) | (L > T)).any()):
            raise ValueError(f"lengths must lie in [1, {T}]")
    grid = (
        torch.linspace(0.0, 1.0, n, device=dev, dtype=dt) if n > 1 else torch.zeros(1, device=dev, dtype=dt)
    )
    if times is None:
        # k (L - 1) / (n - 1): exact integers where the grids coincide (n == L gives x back unchanged)
        k = torch.arange(n, device=dev, dtype=dt)
        pos = k * (L.to(dt) - 1.0)[..., None] / max(n - 1, 1)  # (..., n) fractional indices
        i0 = pos.floor().long().clamp(min=0)
        i0 = torch.minimum(i0, (L - 2).clamp(min=0)[..., None])
        frac = (pos - i0.to(dt)).clamp(0.0, 1.0)
    else:
        t = as_tensor(times, "times", like=x)
        if t.shape != x.shape[:-1]:
            raise ValueError(
                f"times must have shape {tuple(x.shape[:-1])} (x without features), got {tuple(t.shape)}"
            )
        check_finite(t, "times")
        last = (L - 1)[..., None]
        t0 = t[..., :1]
        t1 = t.gather(-1, last)
        # beyond the valid length, repeat the last stamp so that searchsorted sees a sorted array
        idx = torch.arange(T, device=dev)
        t_valid = torch.where(idx < L[..., None], t, t1)
        if T > 1 and bool((t_valid.diff(dim=-1) < 0).any()):
            raise ValueError("times must be non-decreasing within each sequence")
        tq = t0 + grid * (t1 - t0)  # (..., n)
        i0 = torch.searchsorted(t_valid.contiguous(), tq.contiguous(), right=True) - 1
        i0 = torch.minimum(i0.clamp(min=0), (L - 2).clamp(min=0)[..., None])
        ta = t_valid.gather(-1, i0)
        tb = t_valid.gather(-1, torch.minimum(i0 + 1, last))
        span = tb - ta
        frac = torch.where(span > 0, (tq - ta) / torch.where(span > 0, span, torch.ones_like(span)), 0.0)
        frac = frac.clamp(0.0, 1.0)
    i1 = torch.minimum(i0 + 1, (L - 1)[..., None])
    D = x.shape[-1]
    xa = x.gather(-2, i0[..., None].expand(*batch, n, D))
    xb = x.gather(-2, i1[..., None].expand(*batch, n, D))
    return xa + frac[..., None] * (xb - xa)


def resample_quaternions(
    q: ArrayLike,
    n: int,
    *,
    lengths: ArrayLike | None = None,
    times: ArrayLike | None = None,
) -> torch.Tensor:
    """Resample unit-quaternion trajectories ``(..., T, 4)`` to ``n`` points.

    The sequence is made sign-continuous (:func:`~lfd_torch.geometry.quat_make_continuous`), linearly
    interpolated and renormalised (nlerp; within a step it deviates from slerp by ``O(angle^3)``).
    """
    q = as_tensor(q, "q")
    if q.ndim < 2 or q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., T, 4) with components (w, x, y, z), got {tuple(q.shape)}")
    r = resample(quat_make_continuous(q, dim=-2), n, lengths=lengths, times=times)
    return r / torch.linalg.vector_norm(r, dim=-1, keepdim=True).clamp_min(1e-12)
