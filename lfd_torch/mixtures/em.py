"""Batched expectation-maximisation for (task-parameterised) Gaussian mixtures.

One routine serves both models: the data is seen from J frames, ``X`` (B, J, N, D). A plain GMM is the
case J = 1. The E-step uses the joint likelihood over frames, ``log p(xi_n | k) = sum_j log
N(xi_n^(j); mu_k^(j), Sigma_k^(j))`` (seed 000 sec. 2.2.1; seed 004 sec. 4); the M-step updates each
frame's parameters from that frame's data with the shared responsibilities (seed 001 eq. 3). B
independent problems (models, restarts, the K of a BIC sweep) run in one call; each stops updating once
its own log-likelihood change falls under ``tol``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from lfd_torch.mixtures.gaussian import component_log_prob, safe_cholesky


@dataclass
class MixtureParams:
    """Mixture parameters for B problems: weights (B, K), means (B, J, K, D), covariances (B, J, K, D, D)."""

    weights: torch.Tensor
    means: torch.Tensor
    covariances: torch.Tensor


@dataclass
class EMResult:
    """Fitted parameters plus per-problem diagnostics.

    ``log_likelihood`` (B,) is the mean per-point (joint-over-frames) log-likelihood of the final
    parameters; ``converged`` (B,) and ``n_iter`` (B,) are per problem.
    """

    params: MixtureParams
    log_likelihood: torch.Tensor
    converged: torch.Tensor
    n_iter: torch.Tensor


def m_step(
    x: torch.Tensor,
    resp: torch.Tensor,
    reg_diag: torch.Tensor,
    active: torch.Tensor,
    previous: MixtureParams | None = None,
) -> MixtureParams:
    """Maximisation step (seed 001 eq. 3) with a diagonal covariance floor.

    :param x: (B or 1, J, N, D) data.
    :param resp: (B, K, N) responsibilities.
    :param reg_diag: (J, D) or (B, J, D) floor added to every covariance diagonal.
    :param active: (B, K) bool; inactive components get weight 0 and placeholder parameters.
    :param previous: parameters to keep for components that received no mass (empty components).
    """
    eps = 10.0 * torch.finfo(x.dtype).eps
    nk_raw = resp.sum(-1)  # (B, K)
    nk = nk_raw + eps
    means = torch.einsum("bkn,bjnd->bjkd", resp, x.expand(resp.shape[0], *x.shape[1:])) / nk[:, None, :, None]
    diff = x.unsqueeze(2) - means.unsqueeze(3)  # (B, J, K, N, D)
    covs = torch.einsum("bkn,bjknd,bjkne->bjkde", resp, diff, diff) / nk[:, None, :, None, None]
    if reg_diag.ndim == 2:
        reg_diag = reg_diag.unsqueeze(0)
    covs = covs + torch.diag_embed(reg_diag).unsqueeze(2)
    eye = torch.eye(x.shape[-1], dtype=x.dtype, device=x.device)
    act = active[:, None, :, None]
    means = torch.where(act, means, torch.zeros_like(means))
    covs = torch.where(act.unsqueeze(-1), covs, eye.expand_as(covs))
    if previous is not None:
        empty = (nk_raw < 1e-8 * x.shape[-2])[:, None, :, None] & act
        means = torch.where(empty, previous.means, means)
        covs = torch.where(empty.unsqueeze(-1), previous.covariances, covs)
    weights = torch.where(active, nk, torch.zeros_like(nk))
    weights = weights / weights.sum(-1, keepdim=True)
    return MixtureParams(weights, means, 0.5 * (covs + covs.transpose(-1, -2)))


def e_step(x: torch.Tensor, params: MixtureParams) -> tuple[torch.Tensor, torch.Tensor]:
    """Expectation step in the log domain.

    :param x: (B or 1, J, N, D).
    :return: mean log-likelihood per problem (B,) and log-responsibilities (B, K, N).
    """
    chol = safe_cholesky(params.covariances, "component covariance")
    log_p = component_log_prob(x, params.means, chol).sum(1)  # (B, K, N): joint over frames
    log_w = torch.where(params.weights > 0, params.weights.log(), float("-inf"))
    weighted = log_p + log_w.unsqueeze(-1)
    log_norm = torch.logsumexp(weighted, dim=1)  # (B, N)
    return log_norm.mean(-1), weighted - log_norm.unsqueeze(1)


def run_em(
    x: torch.Tensor,
    init: MixtureParams,
    reg_diag: torch.Tensor,
    active: torch.Tensor,
    max_iter: int,
    tol: float,
) -> EMResult:
    """Iterate E and M steps from ``init`` until every problem converged or ``max_iter``.

    The iteration matches scikit-learn's ``GaussianMixture``: E-step, M-step, then stop when the
    change of the mean log-likelihood (of the E-step) is below ``tol``. Converged problems keep their
    parameters while the others continue.
    """
    b = init.weights.shape[0]
    params = init
    lower = torch.full((b,), float("-inf"), dtype=x.dtype, device=x.device)
    converged = torch.zeros(b, dtype=torch.bool, device=x.device)
    n_iter = torch.zeros(b, dtype=torch.long, device=x.device)
    for _ in range(max_iter):
        ll, log_resp = e_step(x, params)
        new = m_step(x, log_resp.exp(), reg_diag, active, previous=params)
        keep = converged[:, None, None, None]
        params = MixtureParams(
            torch.where(converged[:, None], params.weights, new.weights),
            torch.where(keep, params.means, new.means),
            torch.where(keep.unsqueeze(-1), params.covariances, new.covariances),
        )
        change = (ll - lower).abs()
        lower = torch.where(converged, lower, ll)
        n_iter = n_iter + (~converged).long()
        converged = converged | (change < tol)
        if bool(converged.all()):
            break
    final_ll, _ = e_step(x, params)
    return EMResult(params, final_ll, converged, n_iter)
