r"""Model selection over the number of components K: BIC, AIC or held-out-demonstration likelihood.

Every candidate K and every restart is a member of one batched EM call (components beyond a
candidate's K are masked out), so a sweep K = 1..15 x 3 restarts costs one fit of 45 models in
parallel rather than 45 sequential fits.

Criteria (``criterion=``):

* ``"bic"`` (default): ``BIC = -2 N ll + n_p log N`` with ``ll`` the mean per-point log-likelihood of
  the fit on all N points and ``n_p = K - 1 + K J (D + D (D + 1) / 2)``; lowest wins. Seed 000 sec. 3.3
  selects K by BIC (we use the standard form; seed 001 eq. 2 prints log K, a typo).
* ``"aic"``: ``AIC = -2 N ll + 2 n_p``; lowest wins.
* ``"heldout"``: leave-one-demonstration-out predictive log-likelihood. With ``groups`` naming the
  demonstration of every point (M >= 2 demonstrations), fold m fits every candidate K on the points of
  all demonstrations but m and scores demonstration m's ``N_m`` points,

  ``L_m(K) = (1 / N_m) sum_{n in m} log sum_k pi_k^(-m) prod_j N(x_n^(j); mu_k^(j,-m), Sigma_k^(j,-m))``,

  and K maximises ``L(K) = (1 / M) sum_m L_m(K)``; the returned model is the fit on all points with
  that K (the same fit BIC would return for it).

Why held-out demonstrations: the points of one resampled demonstration are strongly correlated, so
BIC's ``N`` counts the resampling density rather than the evidence, and on trajectories BIC picks the
top of the K range and a K that grows with the number of points per demonstration. ``L(K)`` is a
per-point mean over whole unseen demonstrations: resampling every demonstration more densely adds
points along the same curves, which changes each ``L_m`` only by the quadrature error of that mean
(tested: the same K at 25 and 200 points per demonstration where BIC's K changes). A K that fits the
idiosyncrasies of the other demonstrations scores low on the held-out one, so the criterion penalises
over-fitting at the level the data are independent at: the demonstrations.

Batching: all folds whose training sets have the same size (all of them when the demonstrations are
resampled to one length, as the policies do) run as the batch dimension of one EM call (folds x K x
restarts problems); folds of other sizes are grouped by size, one EM call per distinct size (EM's
batch needs one N per call). Scoring is one batched Cholesky solve over folds x K x components x
points. Each fold's k-means++ initialisation draws from the one seeded generator of its EM call, so
results are reproducible for a given ``seed`` and fold order (demonstrations in order of first
appearance in ``groups``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch

from lfd_torch.mixtures._fitting import RegScale, fit_sweep, information_criteria, n_free_parameters
from lfd_torch.mixtures._validation import ArrayLike, as_float_tensor, check_finite, check_ndim
from lfd_torch.mixtures.base import MixtureModel
from lfd_torch.mixtures.gaussian import component_log_prob, safe_cholesky
from lfd_torch.mixtures.gmm import GMM
from lfd_torch.mixtures.tpgmm import TPGMM

Criterion = Literal["bic", "aic", "heldout"]
CRITERIA: tuple[str, ...] = ("bic", "aic", "heldout")


@dataclass
class HeldoutFolds:
    """The leave-one-demonstration-out fits behind ``criterion="heldout"``.

    :ivar groups: the M demonstration labels, in fold order (order of first appearance).
    :ivar n_points: (M,) points of each held-out demonstration.
    :ivar scores: (M, nK) ``L_m(K)``, mean log-likelihood per held-out point (joint over frames).
    :ivar weights: (M, nK, Kmax) fold fits' weights (0 beyond a candidate's K).
    :ivar means: (M, nK, J, Kmax, D).  :ivar covariances: (M, nK, J, Kmax, D, D) (identity beyond K);
        J = 1 for :func:`select_gmm`.
    """

    groups: list[int]
    n_points: torch.Tensor
    scores: torch.Tensor
    weights: torch.Tensor
    means: torch.Tensor
    covariances: torch.Tensor


@dataclass
class SelectionResult:
    """Outcome of a sweep over the candidate ``ks``.

    :ivar bic: (nK,) BIC of the fit on all points.  :ivar aic: (nK,) AIC.
    :ivar log_likelihood: (nK,) mean per-point log-likelihood of the fit on all points.
    :ivar best_k: the chosen K.  :ivar model: the fit on all points with ``best_k`` components.
    :ivar criterion: the criterion that chose ``best_k``.
    :ivar heldout: (nK,) ``L(K)``, mean over folds of the held-out per-point log-likelihood, when
        ``groups`` were given (always for ``criterion="heldout"``), else None.
    :ivar folds: the fold fits and per-fold scores (:class:`HeldoutFolds`), or None.
    """

    ks: list[int]
    bic: torch.Tensor
    aic: torch.Tensor
    log_likelihood: torch.Tensor
    best_k: int
    model: GMM | TPGMM
    criterion: str = "bic"
    heldout: torch.Tensor | None = None
    folds: HeldoutFolds | None = None

    @property
    def scores(self) -> torch.Tensor:
        """(nK,) the chosen criterion's values (lower is better for BIC / AIC, higher for heldout)."""
        if self.criterion == "heldout":
            assert self.heldout is not None
            return self.heldout
        return self.bic if self.criterion == "bic" else self.aic


def _check_groups(groups: ArrayLike, n: int) -> tuple[torch.Tensor, list[int], torch.Tensor]:
    """Validate ``groups`` (N,) integer labels; return them as int64, the labels in order of first
    appearance, and the fold index of every point (N,)."""
    g = torch.as_tensor(groups)
    if g.ndim != 1 or g.shape[0] != n:
        raise ValueError(
            f"groups must have shape (N={n},), one demonstration label per point, got {tuple(g.shape)}"
        )
    if g.is_floating_point():
        if not bool(torch.isfinite(g).all()) or not bool((g == g.round()).all()):
            raise ValueError("groups must hold integer demonstration labels, got non-integer values")
    elif g.dtype == torch.bool or g.is_complex():
        raise ValueError(f"groups must hold integer demonstration labels, got dtype {g.dtype}")
    g = g.to(torch.int64).cpu()
    uniq, inverse = torch.unique(g, return_inverse=True)
    first = torch.full((uniq.shape[0],), n, dtype=torch.int64).scatter_reduce(
        0, inverse, torch.arange(n), reduce="amin"
    )
    order = torch.argsort(first)  # fold order: first appearance
    rank = torch.empty_like(order)
    rank[order] = torch.arange(order.shape[0])
    return g, [int(v) for v in uniq[order]], rank[inverse]


def _mixture_log_prob(
    weights: torch.Tensor, means: torch.Tensor, covariances: torch.Tensor, x: torch.Tensor
) -> torch.Tensor:
    """Joint-over-frames log-likelihood of points under a batch of (TP-)GMMs.

    :param weights: (*B, K) (zero weights are components that do not exist).
    :param means: (*B, J, K, D).  :param covariances: (*B, J, K, D, D).
    :param x: (*B, J, N, D) the points seen from the J frames.
    :return: (*B, N) ``log sum_k pi_k prod_j N(x_n^(j); mu_k^(j), Sigma_k^(j))``.
    """
    chol = safe_cholesky(covariances, "component covariance")
    lp = component_log_prob(x, means, chol).sum(-3)  # (*B, K, N)
    return torch.logsumexp(lp + MixtureModel._log_weights(weights).unsqueeze(-1), dim=-2)


def _heldout(x: torch.Tensor, groups: ArrayLike, ks: list[int], config: dict, progress: bool) -> HeldoutFolds:
    """Leave-one-demonstration-out scores of every K on ``x`` (J, N, D) (module docstring)."""
    j, n, d = x.shape
    _, labels, fold_of = _check_groups(groups, n)
    m = len(labels)
    if m < 2:
        raise ValueError(
            f"criterion='heldout' needs at least 2 demonstrations to hold one out, got {m} "
            f"(groups has the single label {labels[0]}); use criterion='bic' or 'aic'"
        )
    sizes = torch.bincount(fold_of, minlength=m)  # (M,) points per demonstration
    smallest_train = n - int(sizes.max())
    if max(ks) > smallest_train:
        worst = labels[int(sizes.argmax())]
        raise ValueError(
            f"K={max(ks)} exceeds the {smallest_train} training points left when demonstration {worst} "
            f"({int(sizes.max())} of the N={n} points) is held out; use candidates K <= {smallest_train}"
        )
    nk, kmax = len(ks), max(ks)
    scores = torch.empty(m, nk, dtype=x.dtype, device=x.device)
    weights = torch.zeros(m, nk, kmax, dtype=x.dtype, device=x.device)
    means = torch.zeros(m, nk, j, kmax, d, dtype=x.dtype, device=x.device)
    covs = torch.zeros(m, nk, j, kmax, d, d, dtype=x.dtype, device=x.device)
    dev_fold = fold_of.to(x.device)
    for size in torch.unique(sizes).tolist():  # one batched EM call per training-set size
        folds = torch.nonzero(sizes == size).squeeze(-1).tolist()
        held = torch.stack([dev_fold == f for f in folds])  # (B, N)
        order = torch.argsort(held.to(torch.int8), dim=1, stable=True)  # training points first
        xs = x.unsqueeze(0).expand(len(folds), j, n, d).gather(2, order[:, None, :, None].expand(-1, j, n, d))
        train, test = xs[:, :, : n - size], xs[:, :, n - size :]  # (B, J, N - size, D), (B, J, size, D)
        res = fit_sweep(train, ks, progress=progress, **config)
        b = len(folds)
        lp = _mixture_log_prob(
            res.weights,  # (B, nK, Kmax)
            res.means,  # (B, nK, J, Kmax, D)
            res.covariances,
            test.unsqueeze(1).expand(b, nk, j, size, d),
        )  # (B, nK, size)
        idx = torch.as_tensor(folds, device=x.device)
        scores[idx] = lp.mean(-1)
        weights[idx], means[idx], covs[idx] = res.weights, res.means, res.covariances
    return HeldoutFolds(labels, sizes.to(x.device), scores, weights, means, covs)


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
    groups: ArrayLike | None,
) -> SelectionResult:
    """Sweep on ``x`` (J, N, D) and build the chosen model of ``model_cls``."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {list(CRITERIA)}, got {criterion!r}")
    if criterion == "heldout" and groups is None:
        raise ValueError(
            "criterion='heldout' needs groups=: the demonstration label of every point (N,), so that "
            "whole demonstrations can be held out"
        )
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
    folds = None if groups is None else _heldout(x, groups, ks, config, progress)
    heldout = None if folds is None else folds.scores.mean(0)
    if criterion == "heldout":
        assert heldout is not None
        i = int(heldout.argmax())
    else:
        i = int((bic if criterion == "bic" else aic).argmin())
    k = ks[i]
    means, covs = res.means[0, i, :, :k], res.covariances[0, i, :, :k]
    if model_cls is GMM:
        means, covs = means[0], covs[0]
    model = model_cls.from_params(res.weights[0, i, :k], means, covs, **config)
    model.converged_, model.n_iter_, model.lower_bound_ = res.converged[0, i], res.n_iter[0, i], ll[i]
    return SelectionResult(ks, bic, aic, ll, k, model, criterion, heldout, folds)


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
    groups: ArrayLike | None = None,
) -> SelectionResult:
    """Fit a GMM for every K in ``ks`` (``n_init`` restarts each) in one batch; pick K by ``criterion``.

    :param X: (N, D) data.
    :param criterion: ``"bic"`` (default), ``"aic"`` or ``"heldout"`` (module docstring).
    :param groups: (N,) integer demonstration label of every point; needed by ``"heldout"`` (at least
        2 labels; every K must fit the smallest training set). Given with another criterion, the
        held-out scores are computed and reported too.
    :param progress: tqdm bar over the sweep's EM iterations (with the number of fits still running).
    :return: :class:`SelectionResult` with per-K ``bic``, ``aic``, ``log_likelihood`` (mean per point),
        ``heldout`` (with ``groups``) and the chosen :class:`GMM` fitted on all points.
    """
    x = as_float_tensor(X, "X")
    check_ndim(x, "X", (2,), "(N, D)")
    check_finite(x, "X")
    return _select(
        GMM,
        x.unsqueeze(0),
        ks,
        criterion,
        n_init,
        reg_covar,
        reg_scale,
        max_iter,
        tol,
        seed,
        progress,
        groups,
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
    groups: ArrayLike | None = None,
) -> SelectionResult:
    """The TP-GMM counterpart of :func:`select_gmm` on (J, N, D) data, with the joint likelihood over
    frames, ``n_p = K - 1 + K J (D + D (D + 1) / 2)`` and ``groups`` (N,) labelling the points (shared
    by all frames)."""
    x = as_float_tensor(X_frames, "X_frames")
    check_ndim(x, "X_frames", (3,), "(J, N, D)")
    check_finite(x, "X_frames")
    return _select(
        TPGMM, x, ks, criterion, n_init, reg_covar, reg_scale, max_iter, tol, seed, progress, groups
    )
