"""K selection: BIC / AIC / leave-one-demonstration-out likelihood (``criterion="heldout"``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.mixture import GaussianMixture

from lfd_torch import TPGMM
from lfd_torch.mixtures import select_gmm, select_tpgmm


def curve_demos(n_steps: int, n_demos: int = 6, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """``n_demos`` smooth curves ``[t, y, z]`` with per-demonstration amplitude, offset and phase,
    sampled at ``n_steps`` points each: the same demonstrations at any density.

    :return: points (n_demos n_steps, 3) and their demonstration labels (n_demos n_steps,).
    """
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, n_steps, dtype=torch.float64)
    out = []
    for _ in range(n_demos):
        a, o, ph = (s * torch.randn((), generator=g, dtype=torch.float64) for s in (0.15, 0.1, 0.05))
        y = (1 + a) * torch.sin(2 * torch.pi * (t + ph)) + o
        z = torch.cos(3 * t) * (1 + a)
        out.append(torch.stack([t, y, z], -1))
    return torch.cat(out), torch.arange(n_demos).repeat_interleave(n_steps)


def test_heldout_k_does_not_depend_on_resampling_density() -> None:
    picks = {}
    for n_steps in (25, 200):
        x, groups = curve_demos(n_steps)
        res = select_gmm(
            x, ks=range(1, 13), criterion="heldout", groups=groups, reg_covar=1e-4, progress=False
        )
        picks[n_steps] = (res.best_k, res.ks[int(res.bic.argmin())])
    (held_25, bic_25), (held_200, bic_200) = picks[25], picks[200]
    assert bic_25 != bic_200  # BIC counts the resampled points: its K moves with the density
    assert held_25 == held_200


def _sklearn_score(weights: torch.Tensor, means: torch.Tensor, covs: torch.Tensor, x: torch.Tensor) -> float:
    """Mean ``score_samples`` of scikit-learn's GaussianMixture with these parameters (K, D) / (K, D, D)."""
    k = weights.shape[0]
    gm = GaussianMixture(n_components=k, covariance_type="full")
    gm.weights_ = weights.numpy()
    gm.means_ = means.numpy()
    gm.covariances_ = covs.numpy()
    gm.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(covs.numpy()))
    return float(gm.score_samples(x.numpy()).mean())


def test_heldout_fold_scores_match_sklearn_on_held_out_points() -> None:
    x, groups = curve_demos(30, n_demos=4)
    res = select_gmm(x, ks=[1, 3, 5], criterion="heldout", groups=groups, reg_covar=1e-4, progress=False)
    folds = res.folds
    assert folds is not None and folds.groups == [0, 1, 2, 3]
    assert folds.scores.shape == (4, 3) and folds.n_points.tolist() == [30] * 4
    for m in range(4):
        held = x[groups == m]
        for i, k in enumerate(res.ks):
            w, mu, cov = folds.weights[m, i, :k], folds.means[m, i, 0, :k], folds.covariances[m, i, 0, :k]
            assert math.isclose(float(folds.scores[m, i]), _sklearn_score(w, mu, cov, held), rel_tol=1e-10)
    torch.testing.assert_close(res.heldout, folds.scores.mean(0), rtol=0, atol=0)
    assert res.best_k == res.ks[int(res.heldout.argmax())]


def test_heldout_scores_only_points_the_fold_did_not_see() -> None:
    x, groups = curve_demos(30, n_demos=5)
    x = x.clone()
    x[groups == 2, 1] += 3.0  # demonstration 2 lies far from the others
    res = select_gmm(x, ks=[2, 4], criterion="heldout", groups=groups, reg_covar=1e-4, progress=False)
    scores = res.folds.scores  # (5, 2)
    others = scores[[0, 1, 3, 4]]
    assert bool((scores[2] < others.min(0).values - 10.0).all())  # unseen: far less likely
    # trained on all points, the far demonstration is explained as well as the rest
    per_point = res.model.log_prob(x)
    assert float(per_point[groups == 2].mean()) > float(others.max()) - 10.0


def test_heldout_tpgmm_scores_are_the_models_joint_likelihood() -> None:
    x, groups = curve_demos(20, n_demos=4)
    xf = torch.stack([x, 2.0 * x + torch.tensor([0.0, 1.0, -1.0], dtype=torch.float64)])  # (J=2, N, D)
    res = select_tpgmm(xf, ks=[1, 2, 4], criterion="heldout", groups=groups, reg_covar=1e-4, progress=False)
    folds = res.folds
    assert folds.means.shape == (4, 3, 2, 4, 3)
    for m in range(4):
        for i, k in enumerate(res.ks):
            tp = TPGMM.from_params(
                folds.weights[m, i, :k], folds.means[m, i, :, :k], folds.covariances[m, i, :, :k]
            )
            torch.testing.assert_close(folds.scores[m, i], tp.score(xf[:, groups == m]), rtol=1e-12, atol=0)


def test_heldout_with_demonstrations_of_different_lengths() -> None:
    parts = [curve_demos(n, n_demos=1, seed=s)[0] for n, s in ((20, 0), (35, 1), (20, 2), (50, 3))]
    x = torch.cat(parts)
    groups = torch.cat([torch.full((p.shape[0],), 10 + i) for i, p in enumerate(parts)])
    res = select_gmm(x, ks=[1, 2, 3], criterion="heldout", groups=groups, reg_covar=1e-4, progress=False)
    assert res.folds.groups == [10, 11, 12, 13] and res.folds.n_points.tolist() == [20, 35, 20, 50]
    for m, label in enumerate(res.folds.groups):
        held = x[groups == label]
        w, mu, cov = (
            res.folds.weights[m, 1, :2],
            res.folds.means[m, 1, 0, :2],
            res.folds.covariances[m, 1, 0, :2],
        )
        assert math.isclose(float(res.folds.scores[m, 1]), _sklearn_score(w, mu, cov, held), rel_tol=1e-10)


def test_bic_default_and_aic() -> None:
    x, groups = curve_demos(40, n_demos=4)
    plain = select_gmm(x, ks=range(1, 7), progress=False)
    with_groups = select_gmm(x, ks=range(1, 7), groups=groups, progress=False)
    assert plain.criterion == "bic" and plain.heldout is None and plain.folds is None
    assert with_groups.best_k == plain.best_k == plain.ks[int(plain.bic.argmin())]
    torch.testing.assert_close(with_groups.model.means, plain.model.means, rtol=0, atol=0)
    assert with_groups.heldout is not None and with_groups.heldout.shape == (6,)
    aic = select_gmm(x, ks=range(1, 7), criterion="aic", progress=False)
    assert aic.best_k == aic.ks[int(aic.aic.argmin())] and aic.scores is aic.aic


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"criterion": "heldout"}, "criterion='heldout' needs groups="),
        ({"criterion": "heldout", "groups": torch.zeros(80)}, "at least 2 demonstrations"),
        ({"criterion": "heldout", "groups": torch.arange(79)}, r"groups must have shape \(N=80,\)"),
        ({"criterion": "heldout", "groups": torch.arange(80) / 2}, "integer demonstration labels"),
        (
            {"criterion": "heldout", "groups": torch.ones(80, dtype=torch.bool)},
            "integer demonstration labels",
        ),
        (
            {"criterion": "heldout", "groups": torch.arange(80) // 40, "ks": [30, 45]},
            r"K=45 exceeds the 40 training points left when demonstration 0",
        ),
        ({"criterion": "BIC"}, r"criterion must be one of \['bic', 'aic', 'heldout'\]"),
        ({"ks": []}, "ks must name at least one"),
        ({"ks": [0, 2]}, "n_components must be >= 1"),
        ({"ks": [81]}, "exceeds the number of samples N=80"),
    ],
)
def test_selection_errors_name_the_problem(kwargs: dict, message: str) -> None:
    x, _ = curve_demos(20, n_demos=4)
    with pytest.raises(ValueError, match=message):
        select_gmm(x, progress=False, **{"ks": [1, 2], **kwargs})


@settings(max_examples=8)
@given(perm=st.permutations(list(range(4))), offset=st.integers(-5, 5))
def test_heldout_relabelled_groups_give_the_same_folds(perm: list[int], offset: int) -> None:
    x, groups = curve_demos(15, n_demos=4)
    base = select_gmm(x, ks=[1, 2, 3], criterion="heldout", groups=groups, progress=False)
    relabelled = torch.tensor(perm)[groups] * 3 + offset  # any bijection of labels, points in place
    other = select_gmm(x, ks=[1, 2, 3], criterion="heldout", groups=relabelled, progress=False)
    assert other.folds.groups == [perm[i] * 3 + offset for i in range(4)]
    torch.testing.assert_close(other.folds.scores, base.folds.scores, rtol=0, atol=0)
    assert other.best_k == base.best_k


@settings(max_examples=8)
@given(
    log_scale=st.floats(-6.0, 6.0),
    shift=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
    seed=st.integers(0, 3),
)
def test_heldout_is_equivariant_to_scaling_and_shifting(
    log_scale: float, shift: list[float], seed: int
) -> None:
    """``x -> s x + c`` (one scale: the EM's isotropic standardisation, and so its k-means++ start,
    is invariant to it) divides every density by ``s^D``: the scores shift by ``-D log s``, K stays.

    The shift is drawn in units of the scale (``c = s u``, ``|u| <= 1e3``). An absolute shift of 1e3 on
    data scaled by 1e-6 leaves float64 about 7 significant digits of ``x`` (``|c| / s = 1e9``): at
    ``s = 1e-6, c = 1e3`` the scores moved by 5.7e-6, 5.0e-6 of it from rounding ``x s + c`` alone, so
    equivariance to 1e-6 is not a property float64 can have there."""
    x, groups = curve_demos(15, n_demos=4, seed=seed)
    s = 10.0**log_scale
    c = s * torch.tensor(shift, dtype=torch.float64)
    base = select_gmm(x, ks=[1, 2, 3], criterion="heldout", groups=groups, progress=False)
    moved = select_gmm(x * s + c, ks=[1, 2, 3], criterion="heldout", groups=groups, progress=False)
    torch.testing.assert_close(moved.heldout, base.heldout - 3 * math.log(s), rtol=0, atol=1e-6)
    assert moved.best_k == base.best_k
