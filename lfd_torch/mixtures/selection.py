"""Model selection over the number of components by BIC / AIC, as one batched EM computation.

Every candidate K and every restart is a member of one batched EM call (components beyond a
candidate's K are masked out), so a sweep K = 1..15 x 3 restarts costs one fit of 45 models in
parallel rather than 45 sequential fits. Seed 000 selects K by BIC; we use the standard
``BIC = -2 log L + n_p log N`` (seed 001 eq. 2 prints log K, a typo).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch

from lfd_torch.mixtures._fitting import RegScale, fit_sweep, information_criteria, n_free_parameters
from lfd_torch.mixtures._validation import ArrayLike, as_float_tensor, check_finite, check_ndim
from lfd_torch.mixtures.gmm import GMM
from lfd_torch.mixtures.tpgmm import TPGMM

Criterion = Literal["bic", "aic"]


@dataclass
class SelectionResult:
    """Outcome of a sweep: candidate ``ks``, ``bic`` / ``aic`` per K, the chosen ``best_k`` and model."""

    ks: list[int]
    bic: torch.Tensor
    aic: torch.Tensor
    log_likelihood: torch.Tensor
    best_k: int
    model: GMM | TPGMM


def _select(
    model_cls: type[GMM] | type[TPGMM],
    x: torch.Tensor,
    ks: Sequence[int],
    criterion: Criterion,
    n_init: int,
    reg_covar: float,
    reg_scale: RegScale,
    max_iter: int,
    tol: float,
    seed: int,
    progress: bool,
) -> SelectionResult:
    """Sweep on ``x`` (J, N, D) and build the chosen model of ``model_cls``."""
    if criterion not in ("bic", "aic"):
        raise ValueError(f"criterion must be 'bic' or 'aic', got {criterion!r}")
    ks = sorted({int(k) for k in ks})
    if not ks:
        raise ValueError("ks must name at least one number of components")
    config = dict(
        reg_covar=reg_covar, max_iter=max_iter, tol=tol, n_init=n_init, seed=seed, reg_scale=reg_scale
    )
    res = fit_sweep(x.unsqueeze(0), ks, progress=progress, **config)
    j, n, d = x.shape
    n_p = torch.tensor([n_free_parameters(k, d, j) for k in ks], dtype=x.dtype, device=x.device)
    ll = res.log_likelihood[0]
    bic, aic = information_criteria(ll, n, n_p)
    i = int((bic if criterion == "bic" else aic).argmin())
    k = ks[i]
    means, covs = res.means[0, i, :, :k], res.covariances[0, i, :, :k]
    if model_cls is GMM:
        means, covs = means[0], covs[0]
    model = model_cls.from_params(res.weights[0, i, :k], means, covs, **config)
    model.converged_, model.n_iter_, model.lower_bound_ = res.converged[0, i], res.n_iter[0, i], ll[i]
    return SelectionResult(ks, bic, aic, ll, k, model)


def select_gmm(
    X: ArrayLike,
    ks: Sequence[int] = range(1, 16),
    criterion: Criterion = "bic",
    n_init: int = 3,
    reg_covar: float = 1e-6,
    reg_scale: RegScale = "variance",
    max_iter: int = 100,
    tol: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> SelectionResult:
    """Fit a GMM for every K in ``ks`` (``n_init`` restarts each) in one batch; pick by BIC or AIC.

    :param X: (N, D) data.
    :param progress: tqdm bar over the sweep's EM iterations (with the number of fits still running).
    :return: :class:`SelectionResult` with per-K ``bic``, ``aic``, ``log_likelihood`` (mean per point)
        and the chosen fitted :class:`GMM`.
    """
    x = as_float_tensor(X, "X")
    check_ndim(x, "X", (2,), "(N, D)")
    check_finite(x, "X")
    return _select(
        GMM, x.unsqueeze(0), ks, criterion, n_init, reg_covar, reg_scale, max_iter, tol, seed, progress
    )


def select_tpgmm(
    X_frames: ArrayLike,
    ks: Sequence[int] = range(1, 16),
    criterion: Criterion = "bic",
    n_init: int = 3,
    reg_covar: float = 1e-6,
    reg_scale: RegScale = "variance",
    max_iter: int = 100,
    tol: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> SelectionResult:
    """The TP-GMM counterpart of :func:`select_gmm` on (J, N, D) data, with the joint likelihood over
    frames and ``n_p = K - 1 + K J (D + D (D + 1) / 2)``."""
    x = as_float_tensor(X_frames, "X_frames")
    check_ndim(x, "X_frames", (3,), "(J, N, D)")
    check_finite(x, "X_frames")
    return _select(TPGMM, x, ks, criterion, n_init, reg_covar, reg_scale, max_iter, tol, seed, progress)
