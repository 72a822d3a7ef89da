"""Input checks for the geometry and alignment modules: tensors in, errors that name the problem."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

ArrayLike = torch.Tensor | np.ndarray | Sequence[float] | Sequence[Sequence[float]]

#: Default tolerance on ``| ||q|| - 1 |`` for inputs that must be unit quaternions.
UNIT_ATOL = 1e-4


def as_tensor(x: ArrayLike, name: str, *, like: torch.Tensor | None = None) -> torch.Tensor:
    """Return ``x`` as a floating tensor; tensors pass through, numpy / lists are converted.

    Integer input becomes float64 (or ``like``'s dtype); with ``like`` the result follows its device and
    dtype.
    """
    if isinstance(x, torch.Tensor):
        t = x
    else:
        try:
            t = torch.as_tensor(np.asarray(x))
        except (TypeError, ValueError) as err:  # ragged lists etc.
            raise TypeError(
                f"{name} must be a tensor or an array of numbers, got {type(x).__name__}"
            ) from err
    if like is not None:
        t = t.to(device=like.device, dtype=like.dtype)
    elif not t.is_floating_point():
        t = t.to(torch.float64)
    return t


def check_last_dims(x: torch.Tensor, name: str, dims: tuple[int, ...], expected: str) -> None:
    """Raise ``ValueError`` unless the trailing dimensions of ``x`` equal ``dims``."""
    k = len(dims)
    if x.ndim < k or tuple(x.shape[x.ndim - k :]) != dims:
        raise ValueError(f"{name} must have shape {expected}, got {tuple(x.shape)}")


def check_finite(x: torch.Tensor, name: str) -> None:
    """Raise ``ValueError`` if ``x`` holds NaN or inf (one host sync)."""
    bad = ~torch.isfinite(x)
    if bool(bad.any()):
        raise ValueError(
            f"{name} contains {int(bad.sum())} NaN or inf value(s) (shape {tuple(x.shape)}); "
            "clean or drop them first"
        )


def check_unit(q: torch.Tensor, name: str, atol: float = UNIT_ATOL) -> None:
    """Raise ``ValueError`` unless every quaternion in ``q`` (..., 4) has norm 1 within ``atol``."""
    err = (torch.linalg.vector_norm(q, dim=-1) - 1.0).abs()
    if err.numel() and bool((err > atol).any()):
        worst = float(err.max())
        n_bad = int((err > atol).sum())
        raise ValueError(
            f"{name} must hold unit quaternions (w, x, y, z) of shape (..., 4); {n_bad} have "
            f"| ||q|| - 1 | > {atol:g} (worst {worst:.3g}). Call quat_normalize first if this is intended."
        )


def check_quat(
    q: ArrayLike, name: str, *, unit: bool = True, like: torch.Tensor | None = None
) -> torch.Tensor:
    """Convert and validate a quaternion tensor of shape (..., 4) in (w, x, y, z) order."""
    t = as_tensor(q, name, like=like)
    check_last_dims(t, name, (4,), "(..., 4) with components (w, x, y, z)")
    check_finite(t, name)
    if unit:
        check_unit(t, name)
    return t
