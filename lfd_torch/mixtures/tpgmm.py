"""Task-parameterised GMM (TP-GMM) and TP-GMR with frame weights (alpha-TP-GMR).

The model (seed 000 eq. 1) is ``{pi_k, {mu_k^(j), Sigma_k^(j)}_{j=1..J}}_{k=1..K}``, fitted by EM on the
demonstrations seen from J task frames, ``X`` (J, N, D) with ``X[j] = A_j^-1 (xi - b_j)``. The E-step
uses the joint likelihood over frames ``prod_j N(X[j, n]; mu_k^(j), Sigma_k^(j))``; the M-step updates
each frame's parameters from that frame's data (seed 000 sec. 2.2.1, seed 004 sec. 4).

Reproduction for new frames ``{A_j, b_j}`` (per query or shared) has two fusion orders:

* ``fusion="components"``: each component's Gaussians are mapped to the world,
  ``N(A_j mu_k^(j) + b_j, A_j Sigma_k^(j) A_j^T)``, multiplied over frames (precision form), then GMR
  on the fused mixture (Calinon's TP-GMM tutorial; seed 004 eq. 3). Frame weights ``alpha_j`` scale
  each frame's transformed component precision at that query (our extension of seed 000 eq. 3).
* ``fusion="outputs"``: GMR in every frame (query mapped into the frame), each frame's conditional
  Gaussian mapped to the world, then the product ``prod_j N(A_j y_j + b_j, A_j Sigma_j A_j^T / alpha_j)``
  — exactly seed 000 eq. 3-4. Needs frames that do not mix inputs with outputs (block-diagonal A).

Frame weights all one reproduce plain TP-GMR.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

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
from lfd_torch.mixtures.gaussian import product_of_gaussians
from lfd_torch.mixtures.gmm import GMM, validate_mixture_params
from lfd_torch.mixtures.gmr import CovarianceForm, condition_mixture, condition_shared

Fusion = Literal["components", "outputs"]


def check_frames(
    A: ArrayLike, b: ArrayLike, n_frames: int, n_dims: int, like: torch.Tensor, n_queries: int | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Validate task frames and broadcast them to per-query form.

    :param A: (J, D, D) shared or (J, M, D, D) per query.
    :param b: (J, D) shared or (J, M, D) per query.
    :return: A (J, M or 1, D, D), b (J, M or 1, D).
    """
    a_t = as_float_tensor(A, "A", like=like)
    b_t = as_float_tensor(b, "b", like=like)
    check_ndim(a_t, "A", (3, 4), f"(J={n_frames}, D={n_dims}, D) or (J, M, D, D)")
    check_ndim(b_t, "b", (2, 3), f"(J={n_frames}, D={n_dims}) or (J, M, D)")
    check_finite(a_t, "A")
    check_finite(b_t, "b")
    if a_t.shape[0] != n_frames or b_t.shape[0] != n_frames:
        raise ValueError(
            f"frames do not match the model: it has J={n_frames} frames, got A {tuple(a_t.shape)} and "
            f"b {tuple(b_t.shape)}"
        )
    if a_t.shape[-2:] != (n_dims, n_dims) or b_t.shape[-1] != n_dims:
        raise ValueError(
            f"frames must act on D={n_dims} dimensions: A (J, [M,] {n_dims}, {n_dims}), "
            f"b (J, [M,] {n_dims}); got A {tuple(a_t.shape)}, b {tuple(b_t.shape)}"
        )
    if a_t.ndim == 3:
        a_t = a_t.unsqueeze(1)
    if b_t.ndim == 2:
        b_t = b_t.unsqueeze(1)
    for name, t in (("A", a_t), ("b", b_t)):
        if n_queries is not None and t.shape[1] not in (1, n_queries):
            raise ValueError(f"per-query {name} has M={t.shape[1]} steps but there are {n_queries} queries")
    check_invertible(a_t)
    return a_t, b_t


def check_invertible(A: torch.Tensor) -> None:
    """Raise ``ValueError`` naming the frame (and query) whose ``A`` is singular.

    A task frame maps frame coordinates to the world, ``xi = A x + b``, so points are seen from it
    through ``A^-1``; ``A`` counts as singular when its smallest singular value is at most
    ``D * eps * (largest)`` (numpy's ``matrix_rank`` tolerance).

    :param A: (J, M, D, D) frames (M = 1 for frames shared by all queries).
    """
    sv = torch.linalg.svdvals(A.detach())  # (J, M, D), descending
    ratio = sv[..., -1] / sv[..., 0].clamp_min(torch.finfo(A.dtype).tiny)
    singular = ratio <= A.shape[-1] * torch.finfo(A.dtype).eps
    if bool(singular.any()):
        j, q = (int(i) for i in torch.nonzero(singular)[0])
        where = f" at query {q}" if A.shape[1] > 1 else ""
        raise ValueError(
            f"A of frame {j} is singular{where} (smallest / largest singular value "
            f"{float(ratio[j, q]):.1e}); task frames must be invertible (xi = A x + b)"
        )


class TPGMM(MixtureModel):
    """Task-parameterised Gaussian mixture (seed 000 eq. 1-4, seed 004 sec. 4).

    Same parameters as :class:`GMM`; ``fit`` takes the data seen from J frames, (J, N, D) (or a batch
    (B, J, N, D) of independent models). After fitting: ``weights`` (K,), ``means`` (J, K, D),
    ``covariances`` (J, K, D, D) (leading B when batched).

    Likelihood used for fitting and model selection: the joint one over frames,
    ``log p(X_n) = log sum_k pi_k prod_j N(X[j, n]; mu_k^(j), Sigma_k^(j))``; free parameters
    ``K - 1 + K J (D + D (D + 1) / 2)``.
    """

    FORMAT = "lfd_torch.TPGMM/1"

    # ------------------------------------------------------------------ construction
    def fit(self, X_frames: ArrayLike, progress: bool = False) -> TPGMM:
        """Fit by EM with the joint-over-frames E-step.

        :param X_frames: (J, N, D) or (B, J, N, D): every point seen from every frame
            (see ``lfd_torch.geometry.project_to_frames``).
        :param progress: tqdm bar over EM iterations.
        """
        x = as_float_tensor(X_frames, "X_frames")
        check_ndim(x, "X_frames", (3, 4), "(J, N, D) or (B, J, N, D)")
        check_finite(x, "X_frames")
        batched = x.ndim == 4
        self._fit_frames(x if batched else x.unsqueeze(0), batched, frames=True, progress=progress)
        return self

    @classmethod
    def from_params(
        cls, weights: ArrayLike, means: ArrayLike, covariances: ArrayLike, **kwargs: Any
    ) -> TPGMM:
        """Build from weights (K,), means (J, K, D), covariances (J, K, D, D) (or with a leading B)."""
        m = as_float_tensor(means, "means")
        w = as_float_tensor(weights, "weights", like=m)
        c = as_float_tensor(covariances, "covariances", like=m)
        check_ndim(w, "weights", (1, 2), "(K,) or (B, K)")
        check_ndim(m, "means", (w.ndim + 2,), "(J, K, D) or (B, J, K, D)")
        validate_mixture_params(w.unsqueeze(-2), m, c)
        tp = cls(n_components=w.shape[-1], **kwargs)
        if w.ndim == 2:
            tp._set(w, m, c, True)
        else:
            tp._set(w.unsqueeze(0), m.unsqueeze(0), c.unsqueeze(0), False)
        return tp

    @property
    def n_frames(self) -> int:
        return self._require_fitted()[1].shape[1]

    def frame_gmm(self, j: int) -> GMM:
        """Frame j's mixture ``{pi_k, mu_k^(j), Sigma_k^(j)}`` as a :class:`GMM` (unbatched models)."""
        return GMM.from_params(self.weights, self.means[..., j, :, :], self.covariances[..., j, :, :, :])

    # ------------------------------------------------------------------ densities
    def _frame_params(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self._require_fitted()

    def _frame_points(self, X_frames: ArrayLike) -> torch.Tensor:
        """Points seen from the frames (J, N, D) or (B, J, N, D), checked, as (B, J, N, D)."""
        w, m, _ = self._require_fitted()
        x = as_float_tensor(X_frames, "X_frames", like=m)
        j, d = m.shape[1], m.shape[-1]
        check_ndim(x, "X_frames", (3, 4), f"(J={j}, N, D={d}) or (B, J, N, D)")
        check_finite(x, "X_frames")
        if x.shape[-3] != j or x.shape[-1] != d:
            raise ValueError(f"X_frames must have shape (J={j}, N, D={d}), got {tuple(x.shape)}")
        if x.ndim == 4 and not self._batched:
            raise ValueError("X_frames is batched but the model is not")
        if x.ndim == 4:
            check_batch(x, w.shape[0], "X_frames", "(J, N, D)")
        return x if x.ndim == 4 else x.unsqueeze(0)

    # ------------------------------------------------------------------ reproduction
    def _unbatched(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        w, m, c = self._require_fitted()
        if self._batched:
            raise TypeError("predict on a batched TPGMM: select a model first with tp[i]")
        return w[0], m[0], c[0]

    def fuse(
        self, A: ArrayLike, b: ArrayLike, frame_weights: ArrayLike | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """World-frame mixture from the product of the transformed frame components.

        :param A: (J, D, D) or (J, M, D, D).  :param b: (J, D) or (J, M, D).
        :param frame_weights: (J,) or (J, M) precision scales, or None.
        :return: weights (K,), means (M or 1, K, D), covariances (M or 1, K, D, D).
        """
        w, m, c = self._unbatched()
        a_t, b_t = check_frames(A, b, m.shape[0], m.shape[-1], m)
        mu = (a_t.unsqueeze(2) @ m.unsqueeze(1).unsqueeze(-1)).squeeze(-1) + b_t.unsqueeze(2)  # (J, M, K, D)
        cov = a_t.unsqueeze(2) @ c.unsqueeze(1) @ a_t.unsqueeze(2).transpose(-1, -2)  # (J, M, K, D, D)
        alpha = None
        if frame_weights is not None:
            alpha = as_float_tensor(frame_weights, "frame_weights", like=m)
            n_steps = alpha.shape[-1] if alpha.ndim == 2 and mu.shape[1] == 1 else mu.shape[1]
            alpha = self._frame_weights(alpha, m.shape[0], n_steps, m)  # (J, M or 1)
            n_steps = max(n_steps, alpha.shape[1])
            mu = mu.expand(-1, n_steps, -1, -1)
            cov = cov.expand(-1, n_steps, -1, -1, -1)
            alpha = alpha.unsqueeze(-1).expand(-1, n_steps, m.shape[1])  # (J, M, K)
        fused_mu, fused_cov = product_of_gaussians(mu, cov, alpha)
        return w, fused_mu, fused_cov

    @staticmethod
    def _frame_weights(frame_weights: ArrayLike, j: int, m: int, like: torch.Tensor) -> torch.Tensor:
        alpha = as_float_tensor(frame_weights, "frame_weights", like=like)
        check_finite(alpha, "frame_weights")
        if alpha.ndim == 1:
            alpha = alpha.unsqueeze(-1)
        if alpha.ndim != 2 or alpha.shape[0] != j or alpha.shape[1] not in (1, m):
            raise ValueError(
                f"frame_weights must have shape (J={j},) or (J={j}, M={m}), got {tuple(alpha.shape)}"
            )
        if bool((alpha <= 0).any()):
            raise ValueError("frame_weights must be positive (they scale precisions)")
        return alpha

    def predict(
        self,
        x_in: ArrayLike,
        A: ArrayLike,
        b: ArrayLike,
        in_dims: Sequence[int],
        out_dims: Sequence[int],
        frame_weights: ArrayLike | None = None,
        fusion: Fusion = "components",
        covariance: CovarianceForm = "exact",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """TP-GMR / alpha-TP-GMR for new task frames.

        :param x_in: (M, Din) world-frame queries ((M,) when Din = 1), e.g. the phase t.
        :param A: (J, D, D) shared or (J, M, D, D) per query.  :param b: (J, D) or (J, M, D).
        :param in_dims: input dimensions; :param out_dims: output dimensions.
        :param frame_weights: alpha (J, M) or (J,), positive; None = all ones (plain TP-GMR). In
            ``"outputs"`` fusion the frame's conditional covariance is divided by alpha (seed 000 eq. 3);
            in ``"components"`` fusion alpha scales the frame's transformed component precisions.
        :param fusion: ``"components"`` or ``"outputs"`` (module docstring).
        :param covariance: GMR covariance form, ``"exact"`` or ``"sum_h2"``.
        :return: mean (M, Dout), covariance (M, Dout, Dout); differentiable w.r.t. x_in, A, b and the
            parameters.
        """
        w, m, c = self._unbatched()
        j, d = m.shape[0], m.shape[-1]
        i_dims = check_dims(in_dims, d, "in_dims")
        o_dims = check_dims(out_dims, d, "out_dims")
        if set(i_dims) & set(o_dims):
            raise ValueError(f"in_dims {i_dims} and out_dims {o_dims} overlap")
        x = as_float_tensor(x_in, "x_in", like=m)
        if x.ndim == 1 and len(i_dims) == 1:
            x = x.unsqueeze(-1)
        check_ndim(x, "x_in", (2,), f"(M, {len(i_dims)})")
        check_finite(x, "x_in")
        if x.shape[-1] != len(i_dims):
            raise ValueError(f"x_in has {x.shape[-1]} columns but in_dims names {len(i_dims)}")
        n_q = x.shape[0]
        a_t, b_t = check_frames(A, b, j, d, m, n_queries=n_q)
        alpha = None if frame_weights is None else self._frame_weights(frame_weights, j, n_q, m)
        log_w = self._log_weights(w)
        if fusion == "components":
            _, fm, fc = self.fuse(a_t, b_t, alpha)
            if fm.shape[0] == 1:  # frames and weights shared by all queries: one fused mixture
                mean, cov, _ = condition_shared(log_w, fm[0], fc[0], x, i_dims, o_dims, covariance)
            else:
                mean, cov, _ = condition_mixture(log_w, fm, fc, x, i_dims, o_dims, covariance)
            return mean, cov
        if fusion != "outputs":
            raise ValueError(f"fusion must be 'components' or 'outputs', got {fusion!r}")
        ii = torch.as_tensor(i_dims, device=m.device)
        oo = torch.as_tensor(o_dims, device=m.device)
        a_io = a_t.index_select(-2, ii).index_select(-1, oo)
        a_oi = a_t.index_select(-2, oo).index_select(-1, ii)
        scale = a_t.abs().amax().clamp_min(1.0)
        if bool((a_io.abs() > 1e-9 * scale).any()) or bool((a_oi.abs() > 1e-9 * scale).any()):
            raise ValueError(
                "fusion='outputs' needs frames that do not mix inputs and outputs "
                "(A[in, out] = A[out, in] = 0); use fusion='components' for such frames"
            )
        a_ii = a_t.index_select(-2, ii).index_select(-1, ii)
        a_oo = a_t.index_select(-2, oo).index_select(-1, oo)
        x_local = torch.linalg.solve(a_ii, (x.unsqueeze(0) - b_t.index_select(-1, ii)).unsqueeze(-1)).squeeze(
            -1
        )
        mean_j, cov_j, _ = condition_shared(
            log_w.expand(m.shape[0], -1), m, c, x_local, i_dims, o_dims, covariance
        )  # (J, M, Dout), (J, M, Dout, Dout)
        mean_w = (a_oo @ mean_j.unsqueeze(-1)).squeeze(-1) + b_t.index_select(-1, oo)
        cov_w = a_oo @ cov_j @ a_oo.transpose(-1, -2)
        if alpha is not None:
            alpha = alpha.expand(j, mean_w.shape[1])
        return product_of_gaussians(mean_w, cov_w, alpha)

    def __repr__(self) -> str:
        fitted = self._weights is not None
        extra = f", J={self.n_frames}, D={self.n_features}" if fitted else ""
        return f"TPGMM(n_components={self.n_components}{extra}, fitted={fitted})"
