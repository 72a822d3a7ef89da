"""Gaussian mixture model fitted by batched EM, with GMR prediction.

>>> gmm = GMM(n_components=8, seed=0).fit(X)            # X (N, D), or (B, N, D) for B models
>>> mean, cov = gmm.predict(t, in_dims=[0], out_dims=[1, 2, 3])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from lfd_torch.mixtures._validation import (
    ArrayLike,
    as_float_tensor,
    check_batch,
    check_dims,
    check_finite,
    check_ndim,
)
from lfd_torch.mixtures.base import MixtureModel
from lfd_torch.mixtures.em import FlatParams
from lfd_torch.mixtures.gaussian import safe_cholesky
from lfd_torch.mixtures.gmr import Conditioner, CovarianceForm, condition_shared, prepare_conditioning


def validate_mixture_params(weights: torch.Tensor, means: torch.Tensor, covariances: torch.Tensor) -> None:
    """Check shapes, finiteness, normalised weights and positive-definite covariances.

    Accepted layouts: weights (*B, K), means (*B, [J,] K, D), covariances (*B, [J,] K, D, D).
    """
    for name, t in (("weights", weights), ("means", means), ("covariances", covariances)):
        check_finite(t, name)
    k = weights.shape[-1]
    if means.ndim < 2 or means.shape[-2] != k:
        raise ValueError(f"means must have shape (..., K={k}, D), got {tuple(means.shape)}")
    d = means.shape[-1]
    if covariances.shape != (*means.shape, d):
        raise ValueError(
            f"covariances must have shape {(*means.shape, d)} to match means {tuple(means.shape)}, "
            f"got {tuple(covariances.shape)}"
        )
    if bool((weights < 0).any()):
        raise ValueError("weights must be non-negative")
    sums = weights.sum(-1)
    if not bool(torch.allclose(sums, torch.ones_like(sums), atol=1e-5)):
        raise ValueError(f"weights must sum to 1 over components, got sums {sums.tolist()}")
    if not bool(torch.allclose(covariances, covariances.transpose(-1, -2), rtol=1e-5, atol=1e-12)):
        raise ValueError("covariances must be symmetric")
    _, info = torch.linalg.cholesky_ex(covariances)
    if bool((info > 0).any()):
        bad = torch.nonzero(info > 0)[0].tolist()
        raise ValueError(f"covariance at index {bad} is not positive definite")


class GMM(MixtureModel):
    """Full-covariance Gaussian mixture fitted by EM in the log domain (seed 001 eq. 1-3).

    :param n_components: K.
    :param reg_covar: covariance floor added to every component's diagonal at each M-step. With
        ``reg_scale="variance"`` (default) the floor on dimension d is ``reg_covar * Var[x_d]``, the
        variance of that dimension over the fitted points (relative to each dimension's own spread, so
        sub-millimetre structure in metres survives and fits are equivariant to per-dimension scaling;
        a constant dimension uses the largest variance); with ``"absolute"`` it is ``reg_covar`` in data
        units (scikit-learn). See ``lfd_torch.mixtures._fitting``.
    :param max_iter: EM iterations at most.
    :param tol: stop when the mean log-likelihood per point changes by less than this (per model).
    :param n_init: restarts from different k-means++ seeds; the best log-likelihood is kept.
    :param seed: seed of the k-means++ initialisation (fits are reproducible).
    :param reg_scale: ``"variance"`` or ``"absolute"``.

    After ``fit``: ``weights`` (K,), ``means`` (K, D), ``covariances`` (K, D, D), with a leading B when
    fitted on a batch (B, N, D); ``converged_``, ``n_iter_`` and ``lower_bound_`` per model.
    Everything stays in torch on the data's device; EM itself runs in float64 (see ``em.py``) and the
    fitted parameters come back in the data's dtype. numpy input is converted.
    """

    FORMAT = "lfd_torch.GMM/1"

    # ------------------------------------------------------------------ construction
    def fit(
        self, X: ArrayLike, init_params: dict[str, ArrayLike] | None = None, progress: bool = False
    ) -> GMM:
        """Fit by EM.

        :param X: (N, D) or (B, N, D) data (B independent models in one call).
        :param init_params: optional ``{"weights", "means", "covariances"}`` to start EM from (then
            k-means++ is skipped; ``n_init`` must be 1). Shapes as the fitted attributes.
        :param progress: tqdm bar over EM iterations.
        """
        x = as_float_tensor(X, "X")
        check_ndim(x, "X", (2, 3), "(N, D) or (B, N, D)")
        check_finite(x, "X")
        batched = x.ndim == 3
        xb = x if batched else x.unsqueeze(0)
        init = None
        if init_params is not None:
            w, m, c = (
                as_float_tensor(init_params[k], k, like=x) for k in ("weights", "means", "covariances")
            )
            if not batched:
                w, m, c = w.unsqueeze(0), m.unsqueeze(0), c.unsqueeze(0)
            init = FlatParams(w, m.unsqueeze(1), c.unsqueeze(1))
        self._fit_frames(xb.unsqueeze(1), batched, frames=False, init=init, progress=progress)
        return self

    @classmethod
    def from_params(cls, weights: ArrayLike, means: ArrayLike, covariances: ArrayLike, **kwargs: Any) -> GMM:
        """Build a model from parameters (kept as given, so gradients flow to them).

        :param weights: (K,) or (B, K).  :param means: (K, D) or (B, K, D).
        :param covariances: (K, D, D) or (B, K, D, D).
        """
        m = as_float_tensor(means, "means")
        w = as_float_tensor(weights, "weights", like=m)
        c = as_float_tensor(covariances, "covariances", like=m)
        check_ndim(w, "weights", (1, 2), "(K,) or (B, K)")
        validate_mixture_params(w, m, c)
        if m.ndim != w.ndim + 1:
            raise ValueError(f"means {tuple(m.shape)} and weights {tuple(w.shape)} disagree on the batch")
        gmm = cls(n_components=w.shape[-1], **kwargs)
        batched = w.ndim == 2
        if batched:
            gmm._set(w, m, c, True)
        else:
            gmm._set(w.unsqueeze(0), m.unsqueeze(0), c.unsqueeze(0), False)
        return gmm

    # ------------------------------------------------------------------ densities
    def _frame_params(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        w, m, c = self._require_fitted()
        return w, m.unsqueeze(1), c.unsqueeze(1)

    def _frame_points(self, X: ArrayLike, name: str = "X") -> torch.Tensor:
        """Points (N, D) or (B, N, D) checked against the model, as (B, 1, N, D)."""
        w, m, _ = self._require_fitted()
        x = as_float_tensor(X, name, like=m)
        check_ndim(x, name, (2, 3), f"(N, {m.shape[-1]}) or (B, N, {m.shape[-1]})")
        check_finite(x, name)
        if x.shape[-1] != m.shape[-1]:
            raise ValueError(f"{name} has {x.shape[-1]} features, the model has {m.shape[-1]}")
        if x.ndim == 3 and not self._batched:
            raise ValueError(f"{name} is batched {tuple(x.shape)} but the model is not; pass (N, D)")
        if x.ndim == 3:
            check_batch(x, w.shape[0], name, "(N, D)")
        return (x if x.ndim == 3 else x.unsqueeze(0)).unsqueeze(1)

    def sample(self, n: int, seed: int | None = None) -> torch.Tensor:
        """Draw n points: (n, D), or (B, n, D) for a batched model."""
        w, m, c = self._require_fitted()
        gen = torch.Generator(device="cpu").manual_seed(self.seed if seed is None else int(seed))
        comp = torch.multinomial(w.detach().to("cpu", torch.float64), int(n), replacement=True, generator=gen)
        comp = comp.to(m.device)
        z = torch.randn(w.shape[0], int(n), m.shape[-1], generator=gen, dtype=torch.float64).to(m)
        chol = safe_cholesky(c, "component covariance")
        bi = torch.arange(w.shape[0], device=m.device).unsqueeze(-1)
        x = m[bi, comp] + (chol[bi, comp] @ z.unsqueeze(-1)).squeeze(-1)
        return x if self._batched else x[0]

    # ------------------------------------------------------------------ regression
    def conditioner(self, in_dims: Sequence[int], out_dims: Sequence[int]) -> Conditioner:
        """The query-independent GMR terms for this split (per-component Cholesky factor of the input
        block, its log-determinant, regression gains, conditional covariances), for repeated queries
        with :func:`lfd_torch.mixtures.gmr.condition_prepared`; ``condition_prepared(conditioner(i, o),
        x)`` is :meth:`predict` ``(x, i, o)`` bit for bit, without validating ``x``. Shapes (K, ...),
        or (B, K, ...) for a batched model. A snapshot: refitting the model does not update it.
        """
        w, m, c = self._require_fitted()
        d = m.shape[-1]
        i_dims = check_dims(in_dims, d, "in_dims")
        o_dims = check_dims(out_dims, d, "out_dims")
        if set(i_dims) & set(o_dims):
            raise ValueError(f"in_dims {i_dims} and out_dims {o_dims} overlap")
        log_w = self._log_weights(w)
        if self._batched:
            return prepare_conditioning(log_w, m, c, i_dims, o_dims)
        return prepare_conditioning(log_w[0], m[0], c[0], i_dims, o_dims)

    def predict(
        self,
        x_in: ArrayLike,
        in_dims: Sequence[int],
        out_dims: Sequence[int],
        covariance: CovarianceForm = "exact",
        return_responsibilities: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor] | tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Gaussian mixture regression (seed 001 eq. 4-5, seed 000 eq. 3).

        :param x_in: (M, Din) queries, or (M,) when Din = 1; (B, M, Din) for a batched model (an
            unbatched (M, Din) is shared by all B).
        :param in_dims: input dimensions; :param out_dims: output dimensions.
        :param covariance: ``"exact"`` (mixture covariance, default) or ``"sum_h2"`` (the papers'
            ``sum h_k^2 Sigma_k``).
        :return: mean (M, Dout) and covariance (M, Dout, Dout) (leading B when batched), and the
            responsibilities (M, K) if asked. Differentiable w.r.t. inputs and parameters.
        """
        w, m, c = self._require_fitted()
        d = m.shape[-1]
        i_dims = check_dims(in_dims, d, "in_dims")
        o_dims = check_dims(out_dims, d, "out_dims")
        if set(i_dims) & set(o_dims):
            raise ValueError(f"in_dims {i_dims} and out_dims {o_dims} overlap")
        x = as_float_tensor(x_in, "x_in", like=m)
        if x.ndim == 1 and len(i_dims) == 1:
            x = x.unsqueeze(-1)
        check_ndim(x, "x_in", (2, 3), f"(M, {len(i_dims)}) or (B, M, {len(i_dims)})")
        check_finite(x, "x_in")
        if x.shape[-1] != len(i_dims):
            raise ValueError(f"x_in has {x.shape[-1]} columns but in_dims names {len(i_dims)}")
        if x.ndim == 3 and not self._batched:
            raise ValueError("x_in is batched (B, M, Din) but the model is not")
        if x.ndim == 3:
            check_batch(x, w.shape[0], "x_in", "(M, Din)")
        log_w = self._log_weights(w)
        if self._batched:
            xb = x if x.ndim == 3 else x.unsqueeze(0).expand(w.shape[0], -1, -1)
            mean, cov, h = condition_shared(log_w, m, c, xb, i_dims, o_dims, covariance)
        else:
            mean, cov, h = condition_shared(log_w[0], m[0], c[0], x, i_dims, o_dims, covariance)
        if return_responsibilities:
            return mean, cov, h
        return mean, cov
