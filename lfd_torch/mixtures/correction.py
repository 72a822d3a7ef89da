"""Correction components: one Gaussian added per local human correction (seed 001 eq. 6-8).

After an unexpected collision at decaying step ``x~`` the operator moves the robot to ``y~``; the
policy's GMM gets a component ``{pi_{K+i}, mu_{K+i}, Sigma_{K+i}}`` with

* eq. 6: ``pi_{K+i} = alpha min_l pi_l / (sum_l pi_l + alpha min_l pi_l)``, ``alpha in (0, 1]``, the
  other priors divided by the same denominator (so all sum to one);
* eq. 7: ``mu_{K+i} = [x~, y~]``;
* eq. 8: ``Sigma_{K+i} = blockdiag(sigma_x, Sigma_y)``, ``Sigma_y`` diagonal and
  ``sigma_x = min(|x~ - x~^-|, |x~ - x~^+|) / 3`` with ``x~^-`` / ``x~^+`` the nearest original
  centres (in x) below / above ``x~``.

Eq. 8 puts ``d / 3`` in the variance slot, while "a third of the distance" reads like a 3-sigma width.
``sigma_x_form="variance"`` (default) follows the paper literally (variance ``d / 3``);
``"std"`` uses ``d / 3`` as a standard deviation (variance ``(d / 3)^2``). Beyond the first / last
centre only the existing side counts; ``d`` is floored at ``min_distance`` (x~ on a centre).

The literal form is not dimensionally consistent (a variance set from a distance), so its width
depends on the unit of x: with x in [0, 1] and centres 0.2 apart, ``d / 3`` as a variance gives a
standard deviation of ~0.13, wider than the original components, and the correction bends the
trajectory over +-0.4 around x~ (``tests/mixtures/test_correction.py`` pins this down); the
``"std"`` reading keeps the effect local to x~.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import torch

from lfd_torch.mixtures._validation import ArrayLike, as_float_tensor, check_finite
from lfd_torch.mixtures.gmm import GMM
from lfd_torch.mixtures.tpgmm import TPGMM, check_frames

SigmaXForm = Literal["variance", "std"]


def correction_prior(weights: torch.Tensor, alpha: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 6: renormalised original priors (K,) and the new prior (scalar)."""
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must lie in (0, 1], got {alpha}")
    extra = weights.min() * alpha
    denom = weights.sum() + extra
    return weights / denom, extra / denom


def correction_time_variance(
    centres_x: torch.Tensor,
    x_tilde: torch.Tensor,
    form: SigmaXForm = "variance",
    min_distance: float | None = None,
) -> torch.Tensor:
    """Eq. 8's ``sigma_x`` from the original centres' decaying-variable coordinates (K,).

    :param min_distance: floor on ``d`` (default: 1e-3 of the centres' span, or 1e-3 for one centre).
    """
    if form not in ("variance", "std"):
        raise ValueError(f"sigma_x_form must be 'variance' or 'std', got {form!r}")
    below = centres_x[centres_x <= x_tilde]
    above = centres_x[centres_x >= x_tilde]
    gaps = []
    if below.numel():
        gaps.append((x_tilde - below.max()).abs())
    if above.numel():
        gaps.append((above.min() - x_tilde).abs())
    d = torch.stack(gaps).min()
    if min_distance is None:
        span = (centres_x.max() - centres_x.min()).item()
        min_distance = 1e-3 * span if span > 0 else 1e-3
    d = d.clamp_min(min_distance)
    third = d / 3.0
    return third if form == "variance" else third.square()


def _default_sigma_y(gmm: GMM, x_tilde: torch.Tensor, x_dim: int, y_dims: list[int]) -> torch.Tensor:
    """Default diagonal ``Sigma_y``: the output-block variances of the component most responsible at x~.

    The variance of a demonstration's component reads as the precision the task requires there
    (seed 001 sec. II-C, [17]); a correction only supplies a position, no correlations.
    """
    _, _, h = gmm.predict(x_tilde.reshape(1, 1), [x_dim], y_dims, return_responsibilities=True)
    k = int(h[0].argmax())
    cov = gmm.covariances[k]
    return cov[y_dims][:, y_dims].diagonal()


def _correction_gaussian(
    like: torch.Tensor,
    centres_x: torch.Tensor,
    x_tilde: float | torch.Tensor,
    y_tilde: ArrayLike,
    sigma_y: ArrayLike | None,
    default_sigma_y: Callable[[torch.Tensor], torch.Tensor],
    x_dim: int,
    sigma_x_form: SigmaXForm,
    min_distance: float | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 7-8 in world coordinates: mean (D,) and diagonal covariance (D, D) of the new component."""
    d = like.shape[-1]
    y_dims = [i for i in range(d) if i != x_dim]
    xt = as_float_tensor(x_tilde, "x_tilde", like=like).reshape(())
    yt = as_float_tensor(y_tilde, "y_tilde", like=like).reshape(-1)
    check_finite(xt, "x_tilde")
    check_finite(yt, "y_tilde")
    if yt.shape[0] != d - 1:
        raise ValueError(f"y_tilde must have shape ({d - 1},), got {tuple(yt.shape)}")
    if sigma_y is None:
        sy = default_sigma_y(xt)
    else:
        sy = as_float_tensor(sigma_y, "sigma_y", like=like).reshape(-1)
        if sy.shape[0] != d - 1 or bool((sy <= 0).any()):
            raise ValueError(f"sigma_y must be ({d - 1},) positive variances, got {sy.tolist()}")
    sx = correction_time_variance(centres_x, xt, sigma_x_form, min_distance)
    mu = torch.empty(d, dtype=like.dtype, device=like.device)
    mu[x_dim] = xt
    mu[y_dims] = yt
    diag = torch.empty(d, dtype=like.dtype, device=like.device)
    diag[x_dim] = sx
    diag[y_dims] = sy
    return mu, torch.diag(diag)


def add_correction(
    gmm: GMM,
    x_tilde: float | torch.Tensor,
    y_tilde: ArrayLike,
    *,
    alpha: float = 1.0,
    sigma_y: ArrayLike | None = None,
    sigma_x_form: SigmaXForm = "variance",
    x_dim: int = 0,
    min_distance: float | None = None,
    original_components: int | None = None,
) -> GMM:
    """Return a new GMM with one correction component (seed 001 eq. 6-8); ``gmm`` is unchanged.

    :param gmm: unbatched GMM over ``[x, y]`` with the decaying/time variable in column ``x_dim``.
    :param x_tilde: decaying step of the correction.
    :param y_tilde: (D - 1,) corrected output (the other columns, in order).
    :param alpha: eq. 6's factor in (0, 1].
    :param sigma_y: (D - 1,) diagonal variances; default: see :func:`_default_sigma_y`.
    :param sigma_x_form: ``"variance"`` (paper, default) or ``"std"``.
    :param original_components: for a model that already carries corrections: its first this many
        components are the original GMM's, whose centres give eq. 8's ``x~^-`` / ``x~^+`` (default:
        every component of ``gmm``). Without it a second correction at an earlier ``x~`` would find
        that correction's centre at distance 0 and shrink to the ``min_distance`` floor.
    """
    if gmm.batch_size is not None:
        raise TypeError("add_correction needs an unbatched GMM; select one with gmm[i]")
    w, m, c = gmm.weights, gmm.means, gmm.covariances
    d = m.shape[-1]
    n_orig = m.shape[0] if original_components is None else int(original_components)
    if not 1 <= n_orig <= m.shape[0]:
        raise ValueError(f"original_components must lie in [1, {m.shape[0]}], got {original_components!r}")
    x_dim = x_dim % d
    y_dims = [i for i in range(d) if i != x_dim]
    mu, cov = _correction_gaussian(
        m,
        m[:n_orig, x_dim],
        x_tilde,
        y_tilde,
        sigma_y,
        lambda xt: _default_sigma_y(gmm, xt, x_dim, y_dims),
        x_dim,
        sigma_x_form,
        min_distance,
    )
    w_old, w_new = correction_prior(w, alpha)
    config = gmm.fit_config()
    return GMM.from_params(
        torch.cat([w_old, w_new.reshape(1)]),
        torch.cat([m, mu.unsqueeze(0)]),
        torch.cat([c, cov.unsqueeze(0)]),
        **config,
    )


def add_tp_correction(
    tp: TPGMM,
    x_tilde: float | torch.Tensor,
    y_tilde: ArrayLike,
    A: ArrayLike,
    b: ArrayLike,
    *,
    alpha: float = 1.0,
    sigma_y: ArrayLike | None = None,
    sigma_x_form: SigmaXForm = "variance",
    x_dim: int = 0,
    min_distance: float | None = None,
    original_components: int | None = None,
) -> TPGMM:
    """The correction of :func:`add_correction` on a TP-GMM, projected into every frame.

    The world-frame component ``N([x~, y~], blockdiag(sigma_x, Sigma_y))`` is mapped into frame j as
    ``N(A_j^-1 (mu - b_j), A_j^-1 Sigma A_j^-T)`` with the frames ``A`` (J, D, D), ``b`` (J, D) of the
    execution where the correction happened. ``sigma_x`` uses the frames' x-centres (x is assumed not
    transformed by the frames, as for time); ``Sigma_y`` defaults to the output variances of the
    most responsible component at x~ of the model fused for these frames. ``original_components``:
    as in :func:`add_correction` (eq. 8's ``x~^-`` / ``x~^+`` from the first this many components).
    """
    w, m, c = tp.weights, tp.means, tp.covariances
    if w.ndim != 1:
        raise TypeError("add_tp_correction needs an unbatched TPGMM")
    j, _, d = m.shape
    x_dim = x_dim % d
    y_dims = [i for i in range(d) if i != x_dim]
    a_t, b_t = check_frames(A, b, j, d, m)
    a_t, b_t = a_t[:, 0], b_t[:, 0]
    n_orig = m.shape[1] if original_components is None else int(original_components)
    if not 1 <= n_orig <= m.shape[1]:
        raise ValueError(f"original_components must lie in [1, {m.shape[1]}], got {original_components!r}")

    def tp_default(xt: torch.Tensor) -> torch.Tensor:
        # world-frame output variances of the component most responsible at x~ in the fused model
        _, fm, fc = tp.fuse(a_t, b_t)
        return _default_sigma_y(GMM.from_params(w, fm[0], fc[0]), xt, x_dim, y_dims)

    mu, cov_w = _correction_gaussian(
        m, m[0, :n_orig, x_dim], x_tilde, y_tilde, sigma_y, tp_default, x_dim, sigma_x_form, min_distance
    )
    w_old, w_new = correction_prior(w, alpha)
    mu_j = torch.linalg.solve(a_t, (mu - b_t).unsqueeze(-1)).squeeze(-1)  # (J, D)
    half = torch.linalg.solve(a_t, cov_w.expand(j, d, d))  # A^-1 Sigma
    cov_j = torch.linalg.solve(a_t, half.transpose(-1, -2)).transpose(-1, -2)  # A^-1 Sigma A^-T
    config = tp.fit_config()
    return TPGMM.from_params(
        torch.cat([w_old, w_new.reshape(1)]),
        torch.cat([m, mu_j.unsqueeze(1)], dim=1),
        torch.cat([c, (0.5 * (cov_j + cov_j.transpose(-1, -2))).unsqueeze(1)], dim=1),
        **config,
    )
