r"""Gaussian mixture regression at one query point in numpy float64: the controller's per-command query.

The one numpy counterpart of :func:`lfd_torch.mixtures.gmr.condition_prepared` (same model, same
formulas, the module docstring of :mod:`lfd_torch.mixtures.gmr`), for the 1 kHz loop's array library:
a controller queries one point of one fitted mixture per command, where torch's per-operation dispatch
costs more than the arithmetic (K = 8, 3 inputs, 6 outputs: ~120 us per query through
:func:`~lfd_torch.mixtures.gmr.condition_prepared` against ~30 us here, measured back to back at load
2-5 on the shared 2-core machine). The query-independent terms come from the torch :class:`Conditioner`
(:meth:`PointConditioner.from_conditioner`: its Cholesky factors, log-determinants, gains and
conditional covariances, plus the inverse Cholesky factors and the constant part of each component's
log-density), so both array libraries share one factorisation.

Agreement: ``tests/mixtures/test_gmr_np.py`` checks mean and covariance against
:func:`~lfd_torch.mixtures.gmr.condition_prepared` to 1e-12 relative on random mixtures and
queries (they differ in the last bits: ``L^-1 (x - mu)`` is a product with the stored inverse here, a
triangular solve in torch, and the sums run in another order); and that no other module defines a
numpy GMR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from lfd_torch.mixtures.gmr import Conditioner, CovarianceForm

__all__ = ["PointConditioner", "condition_point"]


@dataclass(frozen=True)
class PointConditioner:
    """float64 numpy copy of an unbatched :class:`~lfd_torch.mixtures.gmr.Conditioner` (K components,
    Din inputs, Dout outputs) for :func:`condition_point`.

    :ivar log_const: (K,) ``log pi_k - (Din log 2 pi + log |Sigma_k^ii|) / 2``.
    :ivar mu_i: (K, Din) input means.  :ivar mu_o: (K, Dout) output means.
    :ivar chol_inv: (K, Din, Din) ``L_k^-1`` (lower triangular), ``Sigma_k^ii = L_k L_k^T``.
    :ivar gain_t: (K, Din, Dout) ``(Sigma_k^ii)^-1 Sigma_k^io``.
    :ivar ccovs_flat: (K, Dout Dout) the conditional covariances, flattened.
    :ivar n_out: Dout.
    """

    log_const: np.ndarray
    mu_i: np.ndarray
    mu_o: np.ndarray
    chol_inv: np.ndarray
    gain_t: np.ndarray
    ccovs_flat: np.ndarray
    n_out: int

    @classmethod
    def from_conditioner(cls, cond: Conditioner) -> PointConditioner:
        """The numpy terms of an unbatched torch ``cond`` (made by
        :func:`~lfd_torch.mixtures.gmr.prepare_conditioning`); ``ValueError`` for a batched one."""
        if cond.chol_ii.ndim != 3:
            raise ValueError(
                f"PointConditioner needs an unbatched Conditioner (K, Din, Din), got chol_ii of shape "
                f"{tuple(cond.chol_ii.shape)}"
            )

        def f64(t: torch.Tensor) -> np.ndarray:
            return np.ascontiguousarray(t.detach().to("cpu", torch.float64).numpy())

        chol = cond.chol_ii.detach().to("cpu", torch.float64)
        eye = torch.eye(chol.shape[-1], dtype=torch.float64).expand_as(chol)
        chol_inv = torch.linalg.solve_triangular(chol, eye, upper=False)
        din = int(chol.shape[-1])
        log_const = f64(cond.log_weights[:, 0]) - 0.5 * (
            din * math.log(2.0 * math.pi) + f64(cond.log_det[:, 0])
        )
        return cls(
            log_const=log_const,
            mu_i=f64(cond.mu_i[:, 0]),
            mu_o=f64(cond.mu_o[:, 0]),
            chol_inv=f64(chol_inv),
            gain_t=f64(cond.gain_t),
            ccovs_flat=f64(cond.ccovs_flat),
            n_out=int(cond.n_out),
        )

    @property
    def n_components(self) -> int:
        return int(self.mu_i.shape[0])


def condition_point(
    cond: PointConditioner, x: np.ndarray, covariance: CovarianceForm = "exact"
) -> tuple[np.ndarray, np.ndarray]:
    """GMR at one query ``x (Din,)`` (float64): ``h_k ∝ exp(log_const_k - |L_k^-1 (x - mu_k^i)|^2 / 2)``,
    ``mu_k^{o|x} = mu_k^o + (x - mu_k^i)^T gain_k``, the mean ``sum_k h_k mu_k^{o|x}`` and the
    ``"exact"`` or ``"sum_h2"`` covariance of :mod:`lfd_torch.mixtures.gmr`.

    No validation of ``x`` (the controller's own float64 query); ``covariance`` is checked.

    :return: mean ``(Dout,)``, covariance ``(Dout, Dout)``.
    """
    diff = x - cond.mu_i  # (K, Din)
    z = cond.chol_inv @ diff[:, :, None]  # (K, Din, 1)
    log_h = cond.log_const - 0.5 * (z * z).sum(axis=(1, 2))  # (K,)
    e = np.exp(log_h - log_h.max())
    h = e / e.sum()  # (K,)
    cmeans = cond.mu_o + (diff[:, None, :] @ cond.gain_t)[:, 0]  # (K, Dout)
    mean = h @ cmeans  # (Dout,)
    dout = cond.n_out
    if covariance == "exact":
        dev = cmeans - mean
        cov = (h @ cond.ccovs_flat).reshape(dout, dout) + (h[:, None] * dev).T @ dev
    elif covariance == "sum_h2":
        cov = ((h * h) @ cond.ccovs_flat).reshape(dout, dout)
    else:
        raise ValueError(f"covariance must be 'exact' or 'sum_h2', got {covariance!r}")
    return mean, cov
