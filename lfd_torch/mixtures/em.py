"""Batched expectation-maximisation for (task-parameterised) Gaussian mixtures.

One routine serves both models: the data are seen from J frames, ``X`` (B, J, N, D); a plain GMM is
J = 1. The E-step uses the joint likelihood over frames, ``log p(xi_n | k) = sum_j log
N(xi_n^(j); mu_k^(j), Sigma_k^(j))`` (seed 000 sec. 2.2.1; seed 004 sec. 4); the M-step updates each
frame's parameters from that frame's data with the shared responsibilities (seed 001 eq. 3).

Many problems are solved at once: for each of the B data sets, P problems (candidate K x restarts
in a BIC sweep), each with its own number of components. Components of all problems are stored flat,
``C = sum_p K_p`` per data set, so a sweep over K = 1..15 wastes nothing on padding, and a problem
drops out of the computation as soon as its own log-likelihood change falls under ``tol``.

Both steps are written as one matrix product each over quadratic features
``phi(x) = [x_d x_e (d <= e), x_d, 1]`` of every frame:

* E-step: ``log N(x; mu, Sigma) = phi(x) . w`` with ``w`` from the precision ``P = Sigma^-1``
  (``-P_dd / 2``, ``-P_de``, ``P mu``, ``-(D log 2 pi + log|Sigma| + mu' P mu) / 2``), so the log-densities
  of all components and all frames are ``Phi (N, J F) @ W (J F, C)``;
* M-step: the sufficient statistics ``sum_n r_nk phi(x_n)`` are ``R^T (C, N) @ Phi``; then
  ``mu = S1 / N_k`` and ``Sigma = S2 / N_k - mu mu^T`` (plus the floor).

The expanded forms cancel digits when a component is much tighter than its distance from the
origin, so EM runs in float64 on centred, scaled data (see ``_fitting``) whatever the input dtype;
results are cast back. Log-densities of fitted models (``GMM.log_prob``) use Cholesky solves instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tqdm.auto import tqdm

from lfd_torch.mixtures.gaussian import log_det_from_cholesky, safe_cholesky


@dataclass
class Layout:
    """Which problem each flat component belongs to: ``problem_of`` (C,), ``slot_of`` (C,) its index
    within the problem, ``n_problems`` P and ``kmax`` the largest K."""

    problem_of: torch.Tensor
    slot_of: torch.Tensor
    n_problems: int
    kmax: int

    @classmethod
    def from_ks(cls, ks: list[int], device: torch.device) -> Layout:
        problem_of = torch.cat([torch.full((k,), p, dtype=torch.long) for p, k in enumerate(ks)]).to(device)
        slot_of = torch.cat([torch.arange(k) for k in ks]).to(device)
        return cls(problem_of, slot_of, len(ks), max(ks))


@dataclass
class FlatParams:
    """Flat mixture parameters: weights (B, C), means (B, J, C, D), covariances (B, J, C, D, D)."""

    weights: torch.Tensor
    means: torch.Tensor
    covariances: torch.Tensor


@dataclass
class EMResult:
    """Fitted flat parameters and per-problem diagnostics (B, P): mean per-point log-likelihood of
    the final parameters, convergence flags and iteration counts."""

    params: FlatParams
    log_likelihood: torch.Tensor
    converged: torch.Tensor
    n_iter: torch.Tensor


def quadratic_features(x: torch.Tensor) -> torch.Tensor:
    """``phi(x) = [x_d x_e for d <= e, x_d, 1]`` per frame, concatenated over frames.

    :param x: (B, J, N, D).
    :return: (B, N, J F) with ``F = D (D + 1) / 2 + D + 1``.
    """
    b, j, n, d = x.shape
    iu = torch.triu_indices(d, d, device=x.device)
    quad = x[..., iu[0]] * x[..., iu[1]]
    ones = torch.ones(b, j, n, 1, dtype=x.dtype, device=x.device)
    return torch.cat([quad, x, ones], -1).permute(0, 2, 1, 3).reshape(b, n, -1)


def log_density_weights(means: torch.Tensor, covariances: torch.Tensor) -> torch.Tensor:
    """Columns ``w`` with ``phi(x) . w = log N(x; mu, Sigma)``, stacked over frames.

    :param means: (B, J, C, D).  :param covariances: (B, J, C, D, D).
    :return: (B, J F, C).
    """
    b, j, c, d = means.shape
    chol = safe_cholesky(covariances, "component covariance")
    prec = torch.cholesky_inverse(chol)
    iu = torch.triu_indices(d, d, device=means.device)
    quad = -prec[..., iu[0], iu[1]] * torch.where(iu[0] == iu[1], 0.5, 1.0).to(means.dtype)
    lin = (prec @ means.unsqueeze(-1)).squeeze(-1)
    log_det = log_det_from_cholesky(chol)
    const = -0.5 * (d * math.log(2.0 * math.pi) + log_det + (lin * means).sum(-1))
    w = torch.cat([quad, lin, const.unsqueeze(-1)], -1)  # (B, J, C, F)
    return w.permute(0, 1, 3, 2).reshape(b, -1, c)


def problem_normalise(
    lp: torch.Tensor, problem: torch.Tensor, n_p: int, valid: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Log-sum-exp over each problem's components, and the responsibilities.

    :param lp: (B, N, C') weighted component log-densities (-inf for unused slots).
    :param problem: (B, C') problem index of each column.
    :param valid: (B, C') which columns are used (default: all).
    :return: per-problem log-likelihood (B, N, P) (-inf where a problem has no column) and
        responsibilities (B, N, C').
    """
    b, n, c = lp.shape
    index = problem.unsqueeze(1).expand(b, n, c)
    lowest = torch.finfo(lp.dtype).min
    # Fast path: one shift per point (the best component over all problems). A problem whose
    # components all lie > ~640 nats below it would underflow; then use per-problem shifts.
    peak = lp.amax(-1, keepdim=True).clamp_min(lowest)
    e = (lp - peak).exp()
    total = torch.zeros(b, n, n_p, dtype=lp.dtype, device=lp.device).scatter_add_(2, index, e)
    used = torch.ones_like(problem, dtype=torch.bool) if valid is None else valid
    counts = torch.zeros(b, n_p, dtype=torch.long, device=lp.device).scatter_add_(1, problem, used.long())
    present = counts > 0
    if bool(((total < 1e-280) & present.unsqueeze(1)).any()):
        peak = torch.full((b, n, n_p), float("-inf"), dtype=lp.dtype, device=lp.device)
        peak = peak.scatter_reduce(2, index, lp, reduce="amax", include_self=True).clamp_min(lowest)
        e = (lp - peak.gather(2, index)).exp()
        total = torch.zeros(b, n, n_p, dtype=lp.dtype, device=lp.device).scatter_add_(2, index, e)
    resp = e / total.clamp_min(torch.finfo(lp.dtype).tiny).gather(2, index)
    return total.log() + peak, resp


def statistics_to_params(
    stats: torch.Tensor, n_frames: int, n_dims: int, reg_diag: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Means and covariances from sufficient statistics.

    :param stats: (B, C, J F) ``sum_n r_nc phi(x_n)``.
    :param reg_diag: (B, J, D) floor added to the covariance diagonals.
    :return: raw component mass N_c (B, C), means (B, J, C, D), covariances (B, J, C, D, D).
    """
    b, c, _ = stats.shape
    d = n_dims
    n_quad = d * (d + 1) // 2
    s = stats.view(b, c, n_frames, n_quad + d + 1).permute(0, 2, 1, 3)  # (B, J, C, F)
    nk_raw = s[:, 0, :, -1]
    nk = (nk_raw + 10.0 * torch.finfo(stats.dtype).eps)[:, None, :, None]
    means = s[..., n_quad : n_quad + d] / nk
    iu = torch.triu_indices(d, d, device=stats.device)
    second = torch.zeros(b, n_frames, c, d, d, dtype=stats.dtype, device=stats.device)
    second[..., iu[0], iu[1]] = s[..., :n_quad] / nk
    second[..., iu[1], iu[0]] = s[..., :n_quad] / nk
    covs = second - means.unsqueeze(-1) * means.unsqueeze(-2)
    covs = 0.5 * (covs + covs.transpose(-1, -2)) + torch.diag_embed(reg_diag).unsqueeze(2)
    return nk_raw, means, covs


def _weights_from_mass(nk_raw: torch.Tensor, problem: torch.Tensor, n_p: int) -> torch.Tensor:
    """Normalise component masses within each problem: (B, C) -> (B, C)."""
    nk = nk_raw + 10.0 * torch.finfo(nk_raw.dtype).eps
    tot = torch.zeros(nk.shape[0], n_p, dtype=nk.dtype, device=nk.device).index_add_(1, problem, nk)
    return nk / tot[:, problem]


def init_from_labels(
    phi: torch.Tensor,
    labels: torch.Tensor,
    layout: Layout,
    n_frames: int,
    n_dims: int,
    reg_diag: torch.Tensor,
) -> FlatParams:
    """Initial parameters from hard labels (B, P, N) (k-means): one M-step on one-hot responsibilities."""
    resp = (labels[:, layout.problem_of, :] == layout.slot_of[None, :, None]).to(phi.dtype)  # (B, C, N)
    stats = resp @ phi
    nk_raw, means, covs = statistics_to_params(stats, n_frames, n_dims, reg_diag)
    return FlatParams(_weights_from_mass(nk_raw, layout.problem_of, layout.n_problems), means, covs)


def run_em(
    x: torch.Tensor,
    init: FlatParams,
    layout: Layout,
    reg_diag: torch.Tensor,
    max_iter: int,
    tol: float,
    progress: bool = False,
    phi: torch.Tensor | None = None,
) -> EMResult:
    """Iterate E and M steps from ``init`` until every problem converged or ``max_iter``.

    Matches scikit-learn's ``GaussianMixture`` loop: E-step, M-step, stop when the change of the
    (E-step) mean log-likelihood is below ``tol``. Converged problems leave the computation.

    :param x: (B, J, N, D) float64 data.
    :param reg_diag: (B, J, D) covariance floor.
    :param progress: show a tqdm bar over iterations with the number of problems still running.
    :param phi: ``quadratic_features(x)`` when the caller has it already (B, N, J F).
    """
    b, j, n, d = x.shape
    phi = quadratic_features(x) if phi is None else phi  # (B, N, J F)
    n_p = layout.n_problems
    weights, means, covs = init.weights.clone(), init.means.clone(), init.covariances.clone()
    lower = torch.full((b, n_p), float("-inf"), dtype=x.dtype, device=x.device)
    converged = torch.zeros(b, n_p, dtype=torch.bool, device=x.device)
    n_iter = torch.zeros(b, n_p, dtype=torch.long, device=x.device)
    bar = tqdm(total=max_iter, desc="EM", unit="it", leave=False, disable=not progress)
    for _ in range(max_iter):
        if progress:
            bar.update(1)
            bar.set_postfix(running=int((~converged).sum()), refresh=False)
        active_c = ~converged[:, layout.problem_of]  # (B, C)
        counts = active_c.sum(1)
        cmax = int(counts.max())
        idx = torch.argsort((~active_c).to(torch.int8), dim=1, stable=True)[:, :cmax]  # (B, C')
        valid = torch.arange(cmax, device=x.device).unsqueeze(0) < counts.unsqueeze(1)
        prob = layout.problem_of[idx]
        g_means = means.gather(2, idx[:, None, :, None].expand(b, j, cmax, d))
        g_covs = covs.gather(2, idx[:, None, :, None, None].expand(b, j, cmax, d, d))
        g_w = weights.gather(1, idx)
        # E-step
        lp = phi @ log_density_weights(g_means, g_covs) + g_w.log().unsqueeze(1)  # (B, N, C')
        lp = torch.where(valid.unsqueeze(1), lp, float("-inf"))
        lse, resp = problem_normalise(lp, prob, n_p, valid)  # (B, N, P), (B, N, C')
        ll = lse.mean(1)  # (B, P), meaningful for active problems
        # M-step on the active components
        stats = resp.transpose(1, 2) @ phi  # (B, C', J F)
        nk_raw, new_means, new_covs = statistics_to_params(stats, j, d, reg_diag)
        keep = nk_raw < 1e-8 * n  # empty component: keep its previous parameters
        new_means = torch.where(keep[:, None, :, None], g_means, new_means)
        new_covs = torch.where(keep[:, None, :, None, None], g_covs, new_covs)
        tot = torch.zeros(b, n_p, dtype=x.dtype, device=x.device).scatter_add_(
            1, prob, torch.where(valid, nk_raw + 10.0 * torch.finfo(x.dtype).eps, 0.0)
        )
        new_w = (nk_raw + 10.0 * torch.finfo(x.dtype).eps) / tot.gather(1, prob)
        # write back the valid slots only
        v = valid
        means.scatter_(
            2,
            idx[:, None, :, None].expand(b, j, cmax, d),
            torch.where(v[:, None, :, None], new_means, g_means),
        )
        covs.scatter_(
            2,
            idx[:, None, :, None, None].expand(b, j, cmax, d, d),
            torch.where(v[:, None, :, None, None], new_covs, g_covs),
        )
        weights.scatter_(1, idx, torch.where(v, new_w, g_w))
        # convergence per problem
        change = (ll - lower).abs()
        active_p = ~converged
        lower = torch.where(active_p, ll, lower)
        n_iter = n_iter + active_p.long()
        converged = converged | (active_p & (change < tol))
        if bool(converged.all()):
            break
    bar.close()
    params = FlatParams(weights, means, 0.5 * (covs + covs.transpose(-1, -2)))
    lp = phi @ log_density_weights(means, params.covariances) + weights.log().unsqueeze(1)
    final = problem_normalise(lp, layout.problem_of.expand(b, -1), n_p)[0].mean(1)
    return EMResult(params, final, converged, n_iter)
