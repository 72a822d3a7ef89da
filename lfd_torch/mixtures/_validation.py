"""Input checks shared by the mixture models: conversion to tensors and errors that name the problem."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

ArrayLike = torch.Tensor | np.ndarray | Sequence[float]


def as_float_tensor(
    x: ArrayLike,
    name: str,
    *,
    like: torch.Tensor | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Convert ``x`` to a floating tensor without leaving torch for tensors that already are.

    numpy arrays keep their float dtype (float64 stays float64); integer input becomes float64 (or
    ``like``'s dtype). When ``like`` is given, the result follows its device and dtype.
    """
    if isinstance(x, torch.Tensor):
        t = x
    else:
        t = torch.as_tensor(np.asarray(x))
    if like is not None:
        t = t.to(device=like.device, dtype=like.dtype)
    elif dtype is not None:
        t = t.to(dtype=dtype)
    elif not t.is_floating_point():
        t = t.to(torch.float64)
    return t


def check_finite(x: torch.Tensor, name: str) -> None:
    """Raise ``ValueError`` if ``x`` holds NaN or inf."""
    if not bool(torch.isfinite(x).all()):
        n_bad = int((~torch.isfinite(x)).sum())
        raise ValueError(f"{name} contains {n_bad} NaN or inf value(s); clean or drop them before fitting")


def check_ndim(x: torch.Tensor, name: str, allowed: Sequence[int], expected: str) -> None:
    """Raise ``ValueError`` unless ``x.ndim`` is one of ``allowed``; ``expected`` spells the shapes."""
    if x.ndim not in allowed:
        raise ValueError(f"{name} must have shape {expected}, got {tuple(x.shape)}")


def check_dims(dims: Sequence[int], n_dims: int, name: str) -> list[int]:
    """Validate an index list into ``n_dims`` features: non-empty, in range, no repeats."""
    out = [int(d) for d in dims]
    if len(out) == 0:
        raise ValueError(f"{name} must name at least one dimension")
    if len(set(out)) != len(out):
        raise ValueError(f"{name} has repeated dimensions: {out}")
    bad = [d for d in out if not -n_dims <= d < n_dims]
    if bad:
        raise ValueError(f"{name} {bad} out of range for data with {n_dims} dimensions")
    return [d % n_dims for d in out]
