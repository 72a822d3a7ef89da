"""Fit many (TP-)GMMs in one batched EM call: batch members x candidate K x restarts.

Data are centred and divided by one scale per frame (the root-mean-square standard deviation
over dimensions) before EM. The scale is isotropic on purpose: k-means++ then sees the data's own
geometry (in a trajectory, the time axis dominates and clusters follow time, as in the papers),
instead of amplifying millimetre noise on one axis to the size of the time axis. The covariance floor
is added to the diagonal of every component covariance at every M-step (and in the initialisation
from the k-means++ labels), per dimension:

* ``reg_scale="variance"`` (default): ``reg_covar * Var[x_d]`` in the data's units, where ``Var[x_d]``
  is the variance (1 / N) of dimension d over all N points being fitted (per frame of a TP-GMM, per
  batch member). Demonstrations that scatter by 0.1 mm in metres (variance 1e-8 m^2) keep their
  structure, where an absolute 1e-6 floor would flatten them. The floor is relative to each
  dimension's own variance, never to another dimension's, so a fit of data scaled per dimension,
  ``X * s``, is the scaled fit (means ``* s``, covariances ``* s s^T``, to rounding: tested to 1e-9
  relative for scales 1e-6..1e6). A constant dimension (variance 0 up to the rounding of
  ``N`` equal values, ``Var <= N eps Var + (N eps mean)^2`` as in scikit-learn's scalers, or a
  variance below ``sqrt(tiny)`` = 1.5e-154 times the largest of its frame) takes the largest
  variance of its frame as ``Var[x_d]``, and all-constant data take 1.
* ``reg_scale="absolute"``: ``reg_covar`` in the data's units (scikit-learn's convention).

In units of each dimension's data standard deviation, every covariance then has eigenvalues of at
least ``reg_covar``; Cholesky factorisations are invariant to such diagonal scaling, so they stay
accurate however differently the dimensions are scaled (no jitter was needed with dimension scales
from 1e-8 to 1e8 in one data set).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch

from lfd_torch.mixtures.em import FlatParams, Layout, init_from_labels, quadratic_features, run_em
from lfd_torch.mixtures.kmeans import kmeans_labels

RegScale = Literal["variance", "absolute"]


@dataclass
class SweepFit:
    """Best-of-restarts fits for every batch member and candidate K.

    weights (B, nK, Kmax), means (B, nK, J, Kmax, D), covariances (B, nK, J, Kmax, D, D) in data units
    (components beyond a candidate's K have weight 0); log_likelihood (B, nK) mean per point in data
    units; converged / n_iter (B, nK) of the retained restart.
    """

    ks: list[int]
    weights: torch.Tensor
    means: torch.Tensor
    covariances: torch.Tensor
    log_likelihood: torch.Tensor
    converged: torch.Tensor
    n_iter: torch.Tensor


def standardisation(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Centring, isotropic scale and per-dimension variance of ``x`` (B, J, N, D).

    :return: shift (B, J, D), scale (B, J, 1) and the variance that scales the floor (B, J, D): each
        dimension's own variance, constant dimensions' replaced by the frame's largest (1 if all are).
    """
    n = x.shape[-2]
    shift = x.mean(-2)
    var = x.var(-2, correction=0) if n > 1 else torch.zeros_like(shift)
    # constant up to the rounding of the mean and variance (scikit-learn's _is_constant_feature):
    # N equal values of c give a variance of ~(ulp of c)^2, not 0; and a variance below sqrt(tiny)
    # (1.5e-154 in float64) times the frame's largest would put the floor and the squared features
    # of the (isotropically scaled) EM data near the subnormal range
    info = torch.finfo(x.dtype)
    constant = var <= n * info.eps * var + (n * info.eps * shift) ** 2
    constant = constant | (var < math.sqrt(info.tiny) * var.amax(-1, keepdim=True))
    var = torch.where(constant, 0.0, var)
    top = var.amax(-1, keepdim=True)
    fallback = torch.where(top > 0, top, torch.ones_like(top))
    safe_var = torch.where(constant, fallback.expand_as(var), var)
    scale = var.mean(-1, keepdim=True).sqrt()
    scale = torch.where(scale > 0, scale, torch.ones_like(scale))
    return shift, scale, safe_var


def fit_sweep(
    x: torch.Tensor,
    ks: Sequence[int],
    *,
    n_init: int,
    reg_covar: float,
    reg_scale: RegScale,
    max_iter: int,
    tol: float,
    seed: int,
    init_params: FlatParams | None = None,
    progress: bool = False,
) -> SweepFit:
    """Fit every K in ``ks`` with ``n_init`` restarts for each of B data sets, in one EM call.

    :param x: (B, J, N, D) data seen from J frames (J = 1 for a plain GMM).
    :param init_params: optional starting parameters in data units, weights (B, K), means (B, J, K, D),
        covariances (B, J, K, D, D); only with a single K and n_init = 1 (skips k-means++).
    :param progress: tqdm bar over EM iterations.
    """
    b, j, n, d = x.shape
    ks = [int(k) for k in ks]
    if min(ks) < 1:
        raise ValueError(f"n_components must be >= 1, got {min(ks)}")
    if max(ks) > n:
        raise ValueError(f"n_components={max(ks)} exceeds the number of samples N={n}; use fewer components")
    if reg_covar < 0:
        raise ValueError(f"reg_covar must be >= 0, got {reg_covar}")
    if n_init < 1:
        raise ValueError(f"n_init must be >= 1, got {n_init}")
    kmax, nk = max(ks), len(ks)
    out_dtype = x.dtype
    x = x.to(torch.float64)  # EM in float64 (see em.py); results are cast back to the input dtype
    shift, scale1, safe_var = standardisation(x)
    xw = (x - shift.unsqueeze(-2)) / scale1.unsqueeze(-2)
    if reg_scale == "variance":
        reg = reg_covar * safe_var / scale1.square()
    elif reg_scale == "absolute":
        reg = (reg_covar / scale1.square()).expand_as(shift)
    else:
        raise ValueError(f"reg_scale must be 'variance' or 'absolute', got {reg_scale!r}")

    problem_ks = [k for k in ks for _ in range(n_init)]  # problems ordered (k, restart)
    n_p = len(problem_ks)
    layout = Layout.from_ks(problem_ks, x.device)
    phi = None  # quadratic features, built once when the k-means++ initialisation needs them
    if init_params is not None:
        if nk != 1 or n_init != 1:
            raise ValueError("init_params needs a single n_components and n_init=1")
        w0, m0, c0 = (
            t.to(torch.float64) for t in (init_params.weights, init_params.means, init_params.covariances)
        )
        expected = (b, j, ks[0], d)
        if tuple(m0.shape) != expected or tuple(c0.shape) != (*expected, d) or tuple(w0.shape) != (b, ks[0]):
            raise ValueError(
                f"init_params must have weights {(b, ks[0])}, means {expected}, "
                f"covariances {(*expected, d)}; got {tuple(w0.shape)}, {tuple(m0.shape)}, {tuple(c0.shape)}"
            )
        sc = scale1.unsqueeze(2)  # (B, J, 1, 1)
        init = FlatParams(w0, (m0 - shift.unsqueeze(2)) / sc, c0 / (sc.unsqueeze(-1) ** 2))
    else:
        gen = torch.Generator().manual_seed(int(seed))
        feats = xw.permute(0, 2, 1, 3).reshape(b, n, j * d)
        feats = feats.repeat_interleave(n_p, dim=0)  # (B P, N, J D)
        k_of = torch.tensor(problem_ks, device=x.device).repeat(b)
        active = torch.arange(kmax, device=x.device).unsqueeze(0) < k_of.unsqueeze(1)
        labels = kmeans_labels(feats, kmax, gen, active=active).view(b, n_p, n)
        phi = quadratic_features(xw)
        init = init_from_labels(phi, labels, layout, j, d, reg)

    res = run_em(xw, init, layout, reg, max_iter=max_iter, tol=tol, progress=progress, phi=phi)

    ll = res.log_likelihood.view(b, nk, n_init)
    best = ll.argmax(-1)  # (B, nK)
    best_problem = torch.arange(nk, device=x.device) * n_init + best  # (B, nK)
    offsets = torch.tensor([0] + problem_ks, device=x.device).cumsum(0)[:-1]
    k_t = torch.tensor(ks, device=x.device)
    slots = torch.arange(kmax, device=x.device)
    mask = slots.view(1, 1, -1) < k_t.view(1, -1, 1)  # (1, nK, Kmax)
    cidx = offsets[best_problem].unsqueeze(-1) + torch.minimum(slots.view(1, 1, -1), (k_t - 1).view(1, -1, 1))
    flat = cidx.reshape(b, -1)  # (B, nK Kmax)
    weights = torch.where(mask, res.params.weights.gather(1, flat).view(b, nk, kmax), 0.0)
    means = res.params.means.gather(2, flat[:, None, :, None].expand(b, j, -1, d)).view(b, j, nk, kmax, d)
    covs = res.params.covariances.gather(2, flat[:, None, :, None, None].expand(b, j, -1, d, d))
    covs = covs.view(b, j, nk, kmax, d, d)
    sc = scale1.view(b, j, 1, 1, 1)
    means = (means * sc + shift.view(b, j, 1, 1, d)).permute(0, 2, 1, 3, 4)  # (B, nK, J, Kmax, D)
    covs = (covs * sc.unsqueeze(-1) ** 2).permute(0, 2, 1, 3, 4, 5)
    eye = torch.eye(d, dtype=x.dtype, device=x.device)
    m5 = mask.view(1, nk, 1, kmax)
    means = torch.where(m5.unsqueeze(-1), means, 0.0)
    covs = torch.where(m5[..., None, None], covs, eye)
    log_scale = d * scale1.log().sum((-1, -2))  # (B,)
    ll_best = ll.gather(-1, best.unsqueeze(-1)).squeeze(-1) - log_scale.unsqueeze(-1)
    pick = best_problem
    return SweepFit(
        ks=ks,
        weights=weights.to(out_dtype),
        means=means.to(out_dtype),
        covariances=(0.5 * (covs + covs.transpose(-1, -2))).to(out_dtype),
        log_likelihood=ll_best.to(out_dtype),
        converged=res.converged.gather(1, pick),
        n_iter=res.n_iter.gather(1, pick),
    )


def n_free_parameters(n_components: int, n_dims: int, n_frames: int = 1) -> int:
    """Free parameters of a full-covariance (TP-)GMM: ``K - 1 + K J (D + D (D + 1) / 2)``."""
    return n_components - 1 + n_components * n_frames * (n_dims + n_dims * (n_dims + 1) // 2)


def information_criteria(
    mean_log_likelihood: torch.Tensor, n_samples: int, n_params: int | torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """BIC and AIC from the mean per-point log-likelihood.

    ``BIC = -2 N ll + n_p log N`` (the standard form; seed 001 eq. 2 prints log K, a typo) and
    ``AIC = -2 N ll + 2 n_p``.
    """
    total = -2.0 * n_samples * mean_log_likelihood
    return total + n_params * math.log(n_samples), total + 2.0 * n_params
