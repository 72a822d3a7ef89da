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
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Conditioner:
    """The query-independent terms of GMR for one input / output split of a mixture (or a batch of
    B mixtures), computed once by :func:`prepare_conditioning` and applied to any number of query
    batches by :func:`condition_prepared` (a controller queries one point per command: the
    factorisations are then paid once per model, not per query). Kept in the layout the per-query
    products broadcast in (a singleton query axis), so a query allocates nothing for them.

    :ivar log_weights: (*B, K, 1) log mixing weights.
    :ivar mu_i: (*B, K, 1, Din) input means.  :ivar mu_o: (*B, K, 1, Dout) output means.
    :ivar chol_ii: (*B, K, Din, Din) lower Cholesky factor ``L_k`` of ``Sigma_k^ii``.
    :ivar log_det: (*B, K, 1) ``log |Sigma_k^ii|``.
    :ivar gain_t: (*B, K, Din, Dout) ``(Sigma_k^ii)^-1 Sigma_k^io``.
    :ivar ccovs_flat: (*B, K, Dout Dout) ``Sigma_k^oo - Sigma_k^oi (Sigma_k^ii)^-1 Sigma_k^io``
        (symmetrised), flattened.
    :ivar n_out: Dout.
    """

    log_weights: torch.Tensor
    mu_i: torch.Tensor
    mu_o: torch.Tensor
    chol_ii: torch.Tensor
    log_det: torch.Tensor
    gain_t: torch.Tensor
    ccovs_flat: torch.Tensor
    n_out: int


def prepare_conditioning(
    log_weights: torch.Tensor,
    means: torch.Tensor,
    covariances: torch.Tensor,
    in_dims: Sequence[int],
    out_dims: Sequence[int],
) -> Conditioner:
    """Factorise each component's input block once: :class:`Conditioner` for :func:`condition_prepared`.

    :param log_weights: (*B, K).  :param means: (*B, K, D).  :param covariances: (*B, K, D, D).
    """
    mu_i, mu_o, s_ii, s_io, s_oo = _blocks(means, covariances, in_dims, out_dims)
    chol_ii = safe_cholesky(s_ii, "input-block covariance")  # (*B, K, Din, Din)
    log_det = log_det_from_cholesky(chol_ii)  # (*B, K)
    gain_t = torch.cholesky_solve(s_io, chol_ii)  # (*B, K, Din, Dout) = Sigma_ii^-1 Sigma_io
    ccovs = s_oo - s_io.transpose(-1, -2) @ gain_t  # (*B, K, Dout, Dout)
    ccovs = 0.5 * (ccovs + ccovs.transpose(-1, -2))
    return Conditioner(
        log_weights.unsqueeze(-1),
        mu_i.unsqueeze(-2),
        mu_o.unsqueeze(-2),
        chol_ii,
        log_det.unsqueeze(-1),
        gain_t,
        ccovs.flatten(-2),
        int(ccovs.shape[-1]),
    )


def condition_prepared(
    cond: Conditioner, x_in: torch.Tensor, covariance: CovarianceForm = "exact"
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """GMR for M queries from prepared terms (the per-query part of :func:`condition_shared`).

    ``h_k = softmax_k(log pi_k + log N(x; mu_k^i, Sigma_k^ii))`` with ``log N`` from
    ``z = L_k^-1 (x - mu_k^i)``; ``mu_k^{o|x} = mu_k^o + (x - mu_k^i)^T gain_k``; the mean
    ``sum_k h_k mu_k^{o|x}`` and the covariance of the module docstring.

    :param x_in: (*B, M, Din) queries.
    :return: mean (*B, M, Dout), covariance (*B, M, Dout, Dout), responsibilities (*B, M, K).
    """
    if covariance not in ("exact", "sum_h2"):
        raise ValueError(f"covariance must be 'exact' or 'sum_h2', got {covariance!r}")
    diff = x_in.unsqueeze(-3) - cond.mu_i  # (*B, K, M, Din)
    z = torch.linalg.solve_triangular(cond.chol_ii, diff.transpose(-1, -2), upper=False)  # (*B, K, Din, M)
    din = x_in.shape[-1]
    log_n = -0.5 * (din * math.log(2.0 * math.pi) + cond.log_det + (z * z).sum(-2))  # (*B, K, M)
    h = torch.softmax(log_n + cond.log_weights, dim=-2)  # (*B, K, M)
    cmeans = cond.mu_o + diff @ cond.gain_t  # (*B, K, M, Dout)
    mean = (h.unsqueeze(-1) * cmeans).sum(-3)  # (*B, M, Dout)
    hm = h.transpose(-1, -2)  # (*B, M, K)
    dout = cond.n_out
    if covariance == "exact":
        dev = cmeans - mean.unsqueeze(-3)  # (*B, K, M, Dout)
        spread = (h.unsqueeze(-1) * dev).transpose(-2, -3).transpose(-1, -2) @ dev.transpose(-2, -3)
        cov = (hm @ cond.ccovs_flat).unflatten(-1, (dout, dout)) + spread
    else:
        cov = (hm.square() @ cond.ccovs_flat).unflatten(-1, (dout, dout))
    return mean, cov, hm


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

    The per-component factorisations and regression gains are computed once
    (:func:`prepare_conditioning`) and applied to all queries with batched matrix products over
    components (:func:`condition_prepared`).

    :param log_weights: (*B, K).  :param means: (*B, K, D).  :param covariances: (*B, K, D, D).
    :param x_in: (*B, M, Din) queries (the model's batch dims first).
    :return: mean (*B, M, Dout), covariance (*B, M, Dout, Dout), responsibilities (*B, M, K).
    """
    if covariance not in ("exact", "sum_h2"):
        raise ValueError(f"covariance must be 'exact' or 'sum_h2', got {covariance!r}")
    cond = prepare_conditioning(log_weights, means, covariances, in_dims, out_dims)
    return condition_prepared(cond, x_in, covariance)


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
