r"""Phase and decaying variables that replace absolute time as the GMM / GMR query (seed 000 sec. 3.3,
seed 001 sec. II-B).

* :func:`phase` -- ``t in [0, 1]``, linear in the sample index (seed 000: "a phase variable
  ``t in [0, 1]`` is selected as query variable"); :func:`phase_from_times` does the same from time
  stamps.
* :func:`decaying_variable` -- ``x = exp(-alpha t)``, the canonical-system form of seed 001's *decaying
  variable*. The paper states ``x in [0, 1]`` without giving ``alpha``; we follow the DMP convention:
  ``x`` starts at 1 and decays to ``exp(-alpha)`` at the end of the movement, with the default
  ``alpha = ln(100)`` so that it ends at 0.01. ``normalize=True`` rescales it affinely to span exactly
  ``[0, 1]`` (1 at the start, 0 at the end). Its spacing is dense near the end of the movement, where
  assembly needs precision. (Seed 001 also writes "the decaying term ``x: 0 -> 1``" for the GMR query:
  the ordering of queries does not change GMR; use ``1 - x`` if an increasing variable is wanted.)

All functions return tensors on the requested device / dtype (float32 by default, as torch) and are
batched where they take tensors.
"""

from __future__ import annotations

import math

import torch

from lfd_torch.geometry._checks import ArrayLike, as_tensor, check_finite

#: Default decay rate: ``exp(-alpha) = 0.01`` at the end of the movement.
DEFAULT_ALPHA = math.log(100.0)

__all__ = ["DEFAULT_ALPHA", "decaying_variable", "phase", "phase_from_decaying", "phase_from_times"]


def phase(
    n: int, *, dtype: torch.dtype | None = None, device: torch.device | str | None = None
) -> torch.Tensor:
    """``n`` equally spaced phase values ``t_k = k / (n - 1)`` in ``[0, 1]``, ``(n,)`` (``n = 1``: 0)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if n == 1:
        return torch.zeros(1, dtype=dtype, device=device)
    return torch.linspace(0.0, 1.0, int(n), dtype=dtype, device=device)


def phase_from_times(times: ArrayLike) -> torch.Tensor:
    """Map time stamps ``(..., T)`` affinely to ``[0, 1]`` per sequence: ``(t - t_0) / (t_end - t_0)``."""
    t = as_tensor(times, "times")
    if t.ndim < 1 or t.shape[-1] < 2:
        raise ValueError(f"times must have shape (..., T) with T >= 2, got {tuple(t.shape)}")
    check_finite(t, "times")
    span = t[..., -1:] - t[..., :1]
    if bool((span <= 0).any()):
        raise ValueError("times must end after they start (t_end > t_0) in every sequence")
    return (t - t[..., :1]) / span


def decaying_variable(
    n_or_phase: int | ArrayLike,
    *,
    alpha: float = DEFAULT_ALPHA,
    normalize: bool = False,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    r"""Decaying variable ``x = exp(-alpha t)`` (seed 001 sec. II-B).

    :param n_or_phase: number of samples (then ``t = phase(n)``) or a phase tensor ``(...)`` in ``[0, 1]``.
    :param alpha: decay rate ``> 0``; default ``ln 100`` (``x`` ends at 0.01).
    :param normalize: rescale to ``(x - e^{-alpha}) / (1 - e^{-alpha})``, exactly ``[0, 1]``.
    :return: same shape as the phase, decreasing from 1.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    if isinstance(n_or_phase, int):
        t = phase(n_or_phase, dtype=dtype, device=device)
    else:
        t = as_tensor(n_or_phase, "phase")
        check_finite(t, "phase")
    x = torch.exp(-alpha * t)
    if normalize:
        end = math.exp(-alpha)
        x = (x - end) / (1.0 - end)
    return x


def phase_from_decaying(
    x: ArrayLike, *, alpha: float = DEFAULT_ALPHA, normalize: bool = False
) -> torch.Tensor:
    """Inverse of :func:`decaying_variable`: ``t = -ln(x) / alpha`` (with the same ``normalize``)."""
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    x = as_tensor(x, "x")
    check_finite(x, "x")
    if normalize:
        end = math.exp(-alpha)
        x = x * (1.0 - end) + end
    if bool((x <= 0).any()):
        raise ValueError("the decaying variable must be > 0 to invert (use normalize=True for [0, 1] values)")
    return -torch.log(x) / alpha
