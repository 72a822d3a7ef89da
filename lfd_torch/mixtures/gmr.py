"""Gaussian mixture regression: conditioning a mixture on any input / output split.

``p(y | x) = sum_k h_k(x) N(y; mu_k^{y|x}, Sigma_k^{y|x})`` with
``h_k(x) ∝ pi_k N(x; mu_k^x, Sigma_k^xx)``, ``mu_k^{y|x} = mu_k^y + Sigma_k^yx (Sigma_k^xx)^-1 (x - mu_k^x)``
and ``Sigma_k^{y|x} = Sigma_k^yy - Sigma_k^yx (Sigma_k^xx)^-1 Sigma_k^xy`` (seed 001 eq. 4-5, seed 000
eq. 3). The returned covariance is either the exact covariance of that mixture (default,
``"exact"``: ``sum_k h_k (Sigma_k^{y|x} + (mu_k^{y|x} - mu)(mu_k^{y|x} - mu)^T)``) or the papers'
``sum_k h_k^2 Sigma_k^{y|x}`` (``"sum_h2"``, seed 001 eq. 5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import torch

from lfd_torch.mixtures.gaussian import gaussian_log_prob, log_det_from_cholesky, safe_cholesky

CovarianceForm = Literal["exact", "sum_h2"]


def _blocks(
    means: torch.Tensor, covariances: torch.Tensor, in_dims: Sequence[int], out_dims: Sequence[int]
) -> tuple[torch.Tensor, ...]:
    dev = means.device
    i_idx = torch.as_tensor(list(in_dims), device=dev)
    o_idx = torch.as_tensor(list(out_dims), device=dev)
    mu_i = means.index_select(-1, i_idx)
    mu_o = means.index_select(-1, o_idx)
    s_ii = covariances.index_select(-2, i_idx).index_select(-1, i_idx)
    s_io = covariances.index_select(-2, i_idx).index_select(-1, o_idx)
    s_oo = covariances.index_select(-2, o_idx).index_select(-1, o_idx)
    return mu_i, mu_o, s_ii, s_io, s_oo


def condition_shared(
    log_weights: torch.Tensor,
    means: torch.Tensor,
    covariances: torch.Tensor,
    x_in: torch.Tensor,
    in_dims: Sequence[int],
    out_dims: Sequence[int],
    covariance: CovarianceForm = "exact",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """GMR for M queries of one mixture (or a batch of B mixtures): the fast path.

    The per-component factorisations and regression gains are computed once and applied to all
    queries with batched matrix products over components.

    :param log_weights: (*B, K).  :param means: (*B, K, D).  :param covariances: (*B, K, D, D).
    :param x_in: (*B, M, Din) queries (the model's batch dims first).
    :return: mean (*B, M, Dout), covariance (*B, M, Dout, Dout), responsibilities (*B, M, K).
    """
    if covariance not in ("exact", "sum_h2"):
        raise ValueError(f"covariance must be 'exact' or 'sum_h2', got {covariance!r}")
    mu_i, mu_o, s_ii, s_io, s_oo = _blocks(means, covariances, in_dims, out_dims)
    chol_ii = safe_cholesky(s_ii, "input-block covariance")  # (*B, K, Din, Din)
    diff = x_in.unsqueeze(-3) - mu_i.unsqueeze(-2)  # (*B, K, M, Din)
    z = torch.linalg.solve_triangular(chol_ii, diff.transpose(-1, -2), upper=False)  # (*B, K, Din, M)
    din = x_in.shape[-1]
    log_det = log_det_from_cholesky(chol_ii)  # (*B, K)
    log_n = -0.5 * (din * math.log(2.0 * math.pi) + log_det.unsqueeze(-1) + (z * z).sum(-2))  # (*B, K, M)
    h = torch.softmax(log_n + log_weights.unsqueeze(-1), dim=-2)  # (*B, K, M)
    gain_t = torch.cholesky_solve(s_io, chol_ii)  # (*B, K, Din, Dout) = Sigma_ii^-1 Sigma_io
    cmeans = mu_o.unsqueeze(-2) + diff @ gain_t  # (*B, K, M, Dout)
    ccovs = s_oo - s_io.transpose(-1, -2) @ gain_t  # (*B, K, Dout, Dout)
    ccovs = 0.5 * (ccovs + ccovs.transpose(-1, -2))
    mean = (h.unsqueeze(-1) * cmeans).sum(-3)  # (*B, M, Dout)
    hm = h.transpose(-1, -2)  # (*B, M, K)
    dout = ccovs.shape[-1]
    if covariance == "exact":
        dev = cmeans - mean.unsqueeze(-3)  # (*B, K, M, Dout)
        spread = (h.unsqueeze(-1) * dev).transpose(-2, -3).transpose(-1, -2) @ dev.transpose(-2, -3)
        cov = (hm @ ccovs.flatten(-2)).unflatten(-1, (dout, dout)) + spread
    else:
        cov = (hm.square() @ ccovs.flatten(-2)).unflatten(-1, (dout, dout))
    return mean, cov, hm


def condition_mixture(
    log_weights: torch.Tensor,
    means: torch.Tensor,
    covariances: torch.Tensor,
    x_in: torch.Tensor,
    in_dims: Sequence[int],
    out_dims: Sequence[int],
    covariance: CovarianceForm = "exact",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """GMR with broadcasting over leading dimensions (a model per query allowed; see
    :func:`condition_shared` for the faster path when all queries share the mixture).

    :param log_weights: (*P, K) log mixing weights.
    :param means: (*P, K, D).
    :param covariances: (*P, K, D, D).
    :param x_in: (*Q, Din) queries; ``*P`` and ``*Q`` broadcast (a model per query is allowed).
    :param in_dims: the Din input dimensions (indices into D).
    :param out_dims: the Dout output dimensions.
    :param covariance: ``"exact"`` or ``"sum_h2"`` (see module docstring).
    :return: mean (*, Dout), covariance (*, Dout, Dout), responsibilities h (*, K).
    """
    if covariance not in ("exact", "sum_h2"):
        raise ValueError(f"covariance must be 'exact' or 'sum_h2', got {covariance!r}")
    mu_i, mu_o, s_ii, s_io, s_oo = _blocks(means, covariances, in_dims, out_dims)
    chol_ii = safe_cholesky(s_ii, "input-block covariance")
    x = x_in.unsqueeze(-2)  # (*Q, 1, Din)
    log_h = log_weights + gaussian_log_prob(x, mu_i, chol_ii)
    h = torch.softmax(log_h, dim=-1)  # (*, K)
    gain_t = torch.cholesky_solve(s_io, chol_ii)  # (*P, K, Din, Dout) = Sigma_ii^-1 Sigma_io
    gain = gain_t.transpose(-1, -2)  # Sigma_oi Sigma_ii^-1
    cmeans = mu_o + (gain @ (x - mu_i).unsqueeze(-1)).squeeze(-1)  # (*, K, Dout)
    ccovs = s_oo - gain @ s_io  # (*P, K, Dout, Dout)
    ccovs = 0.5 * (ccovs + ccovs.transpose(-1, -2))
    mean = (h.unsqueeze(-1) * cmeans).sum(-2)
    if covariance == "exact":
        dev_k = cmeans - mean.unsqueeze(-2)
        cov = (h[..., None, None] * (ccovs + dev_k.unsqueeze(-1) * dev_k.unsqueeze(-2))).sum(-3)
    else:
        cov = (h.square()[..., None, None] * ccovs).sum(-3)
    return mean, cov, h
