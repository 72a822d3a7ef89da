"""Batched Gaussian densities through Cholesky factors, and products of Gaussians in precision form."""

from __future__ import annotations

import math

import torch


def safe_cholesky(cov: torch.Tensor, name: str = "covariance") -> torch.Tensor:
    """Cholesky factor of ``cov`` (..., D, D), adding growing jitter where a matrix is not positive definite.

    The jitter starts at ``1e-10`` (float64) / ``1e-6`` (float32) times the mean diagonal and grows by 10x
    up to six times; a matrix that still fails raises ``ValueError``.
    """
    chol, info = torch.linalg.cholesky_ex(cov)
    if not bool((info > 0).any()):
        return chol
    eye = torch.eye(cov.shape[-1], dtype=cov.dtype, device=cov.device)
    scale = (
        cov.diagonal(dim1=-2, dim2=-1)
        .abs()
        .mean(-1, keepdim=True)
        .unsqueeze(-1)
        .clamp_min(torch.finfo(cov.dtype).tiny)
    )
    jitter = 1e-10 if cov.dtype == torch.float64 else 1e-6
    for _ in range(7):
        bad = (info > 0)[..., None, None]
        cov = torch.where(bad, cov + jitter * scale * eye, cov)
        chol, info = torch.linalg.cholesky_ex(cov)
        if not bool((info > 0).any()):
            return chol
        jitter *= 10.0
    raise ValueError(
        f"{name} is not positive definite even after adding jitter (check for NaN or zero variance)"
    )


def log_det_from_cholesky(chol: torch.Tensor) -> torch.Tensor:
    """log |Sigma| from its Cholesky factor (..., D, D) -> (...)."""
    return 2.0 * chol.diagonal(dim1=-2, dim2=-1).log().sum(-1)


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, chol: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, L L^T) with broadcasting.

    :param x: (..., D) points.
    :param mean: (..., D) means (broadcast against ``x``).
    :param chol: (..., D, D) lower Cholesky factors (broadcast against ``x``).
    :return: (...) log-densities.
    """
    diff = (x - mean).unsqueeze(-1)
    chol_b = chol.expand(*torch.broadcast_shapes(chol.shape[:-2], diff.shape[:-2]), *chol.shape[-2:])
    diff_b = diff.expand(*chol_b.shape[:-2], *diff.shape[-2:])
    z = torch.linalg.solve_triangular(chol_b, diff_b, upper=False).squeeze(-1)
    d = x.shape[-1]
    return -0.5 * (d * math.log(2.0 * math.pi) + log_det_from_cholesky(chol_b) + (z * z).sum(-1))


def component_log_prob(x: torch.Tensor, means: torch.Tensor, chol: torch.Tensor) -> torch.Tensor:
    """Log-density of each of N points under each of K components, batched.

    :param x: (*B, N, D) points.
    :param means: (*B, K, D).
    :param chol: (*B, K, D, D) lower Cholesky factors of the component covariances.
    :return: (*B, K, N).
    """
    diff = (x.unsqueeze(-3) - means.unsqueeze(-2)).transpose(-1, -2)  # (*B, K, D, N)
    z = torch.linalg.solve_triangular(chol, diff, upper=False)  # (*B, K, D, N)
    d = x.shape[-1]
    return -0.5 * (d * math.log(2.0 * math.pi) + log_det_from_cholesky(chol).unsqueeze(-1) + (z * z).sum(-2))


def product_of_gaussians(
    means: torch.Tensor, covs: torch.Tensor, precision_weights: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Product of J Gaussians in precision form (seed 000 eq. 3, seed 004 eq. 3).

    ``N(mu, Sigma) ∝ prod_j N(mu_j, Sigma_j / alpha_j)``: ``Sigma = (sum_j alpha_j Sigma_j^-1)^-1`` and
    ``mu = Sigma sum_j alpha_j Sigma_j^-1 mu_j``.

    :param means: (J, ..., D).
    :param covs: (J, ..., D, D).
    :param precision_weights: (J, ...) alpha per Gaussian, or None for all ones.
    :return: mean (..., D) and covariance (..., D, D).
    """
    chol = safe_cholesky(covs, "frame covariance")
    eye = torch.eye(covs.shape[-1], dtype=covs.dtype, device=covs.device)
    prec = torch.cholesky_solve(eye.expand_as(covs), chol)  # Sigma_j^-1
    if precision_weights is not None:
        prec = prec * precision_weights[..., None, None]
    prec_sum = prec.sum(0)
    info = (prec @ means.unsqueeze(-1)).sum(0)
    chol_sum = safe_cholesky(0.5 * (prec_sum + prec_sum.transpose(-1, -2)), "fused precision")
    cov = torch.cholesky_solve(eye.expand_as(prec_sum), chol_sum)
    mean = torch.cholesky_solve(info, chol_sum).squeeze(-1)
    return mean, 0.5 * (cov + cov.transpose(-1, -2))
