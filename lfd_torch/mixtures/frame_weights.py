"""Frame weights alpha for alpha-TP-GMR from aligned demonstrations (seed 000 eq. 4).

``alpha_n^(j) = ||(Sigma~_n^(j))^-1|| / sum_l ||(Sigma~_n^(l))^-1||`` with ``Sigma~_n^(j)`` the covariance,
across demonstrations, of the (aligned) data at step n seen from frame j: a frame in which the demos
agree (small spread) gets a large weight there.

Choices the paper leaves open, documented here:

* norm: the Frobenius norm of the precision by default (``norm="fro"``); ``"spectral"`` uses the
  largest precision eigenvalue (1 / smallest variance).
* regularisation: demonstrations converge onto the frames, so ``Sigma~_n`` is near singular; we add
  ``reg * diag(Var_j)`` with ``Var_j`` the per-dimension variance of frame j's data over all steps
  and demos (relative floor, default ``reg = 1e-3``), plus ``1e-12`` of the largest such variance.
* query grid: the weights live on the demos' phase grid (T steps, t_n = n / (T - 1) unless given);
  :meth:`FrameWeights.at` interpolates them linearly in t (clamped outside the grid). Interpolating
  normalised weights keeps them normalised.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch

from lfd_torch.mixtures._validation import ArrayLike, as_float_tensor, check_dims, check_finite, check_ndim

Norm = Literal["fro", "spectral"]


@dataclass
class FrameWeights:
    """alpha weights (J, T) on a phase grid (T,)."""

    phase: torch.Tensor
    weights: torch.Tensor

    def at(self, t: ArrayLike) -> torch.Tensor:
        """Weights at query phases ``t`` (M,) -> (J, M), by linear interpolation on the phase grid."""
        q = as_float_tensor(t, "t", like=self.phase).reshape(-1)
        check_finite(q, "t")
        grid = self.phase
        q = q.clamp(grid[0], grid[-1])
        hi = torch.searchsorted(grid, q).clamp(1, grid.shape[0] - 1)
        lo = hi - 1
        span = (grid[hi] - grid[lo]).clamp_min(torch.finfo(grid.dtype).tiny)
        frac = (q - grid[lo]) / span
        return self.weights[:, lo] * (1 - frac) + self.weights[:, hi] * frac


def frame_weights_from_demos(
    X_frames: ArrayLike,
    dims: Sequence[int] | None = None,
    phase: ArrayLike | None = None,
    reg: float = 1e-3,
    norm: Norm = "fro",
) -> FrameWeights:
    """Seed 000 eq. 4 from aligned demonstrations seen from each frame.

    :param X_frames: (J, B, T, D): B demos, aligned to T common steps, projected into J frames.
    :param dims: the dimensions whose spread decides the weights (e.g. position); default all.
    :param phase: (T,) increasing phase grid; default ``linspace(0, 1, T)``.
    :param reg: relative covariance floor (module docstring).
    :param norm: ``"fro"`` or ``"spectral"``.
    """
    x = as_float_tensor(X_frames, "X_frames")
    check_ndim(x, "X_frames", (4,), "(J, B, T, D)")
    check_finite(x, "X_frames")
    j, b, t, d = x.shape
    if b < 2:
        raise ValueError(f"frame weights need at least 2 demonstrations to estimate a spread, got B={b}")
    idx = check_dims(dims if dims is not None else range(d), d, "dims")
    x = x[..., idx]
    diff = x - x.mean(1, keepdim=True)
    cov = torch.einsum("jbtd,jbte->jtde", diff, diff) / (b - 1)  # (J, T, d, d)
    var_all = x.reshape(j, -1, len(idx)).var(1, correction=0)  # (J, d)
    floor = reg * var_all + 1e-12 * var_all.amax().clamp_min(torch.finfo(x.dtype).tiny)
    cov = cov + torch.diag_embed(floor).unsqueeze(1)
    if norm == "fro":
        chol = torch.linalg.cholesky(cov)
        eye = torch.eye(len(idx), dtype=x.dtype, device=x.device)
        prec = torch.cholesky_solve(eye.expand_as(cov), chol)
        strength = torch.linalg.matrix_norm(prec, ord="fro")
    elif norm == "spectral":
        strength = 1.0 / torch.linalg.eigvalsh(cov)[..., 0]
    else:
        raise ValueError(f"norm must be 'fro' or 'spectral', got {norm!r}")
    alpha = strength / strength.sum(0, keepdim=True)  # (J, T)
    if phase is None:
        grid = torch.linspace(0.0, 1.0, t, dtype=x.dtype, device=x.device)
    else:
        grid = as_float_tensor(phase, "phase", like=x).reshape(-1)
        if grid.shape[0] != t or bool((grid[1:] <= grid[:-1]).any()):
            raise ValueError(f"phase must be ({t},) strictly increasing")
    return FrameWeights(grid, alpha)
