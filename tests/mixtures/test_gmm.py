"""GMM by EM: parity with scikit-learn, quality, batching, the covariance floor, persistence, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.mixture import GaussianMixture

from lfd_torch import GMM, TPGMM


def test_em_matches_sklearn_from_same_init(demo_points: torch.Tensor) -> None:
    x = demo_points.numpy()
    start = GaussianMixture(5, random_state=1, max_iter=2).fit(x)  # some non-optimal starting point
    init = dict(weights=start.weights_, means=start.means_, covariances=start.covariances_)
    sk = GaussianMixture(
        5,
        weights_init=init["weights"],
        means_init=init["means"],
        precisions_init=np.linalg.inv(init["covariances"]),
        reg_covar=1e-6,
        tol=1e-8,
        max_iter=300,
    ).fit(x)
    ours = GMM(5, reg_covar=1e-6, reg_scale="absolute", tol=1e-8, max_iter=300).fit(x, init_params=init)
    assert int(ours.n_iter_) == sk.n_iter_
    np.testing.assert_allclose(ours.weights.numpy(), sk.weights_, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(ours.means.numpy(), sk.means_, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(ours.covariances.numpy(), sk.covariances_, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(float(ours.score(x)), sk.score(x), rtol=1e-10)
    np.testing.assert_allclose(ours.log_prob(x).numpy(), sk.score_samples(x), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(float(ours.bic(x)), sk.bic(x), rtol=1e-10)
    np.testing.assert_allclose(float(ours.aic(x)), sk.aic(x), rtol=1e-10)


@pytest.mark.parametrize("k", [3, 8])
def test_own_init_quality_not_worse_than_sklearn(demo_points: torch.Tensor, k: int) -> None:
    x = demo_points.numpy()
    sk_scores = [GaussianMixture(k, random_state=s, tol=1e-4).fit(x).score(x) for s in range(3)]
    ours = [float(GMM(k, seed=s, tol=1e-4).fit(x).score(x)) for s in range(3)]
    # Median over seeds: our k-means++ init reaches at least scikit-learn's k-means init (small slack
    # for the relative covariance floor).
    assert np.median(ours) >= np.median(sk_scores) - 0.02


def test_batched_fit_equals_independent_fits(demos: torch.Tensor) -> None:
    a, b = demos[:3].reshape(-1, 4), demos[3:6].reshape(-1, 4)
    init = GMM(4, seed=0, max_iter=3).fit(a)
    p = {"weights": init.weights, "means": init.means, "covariances": init.covariances}
    pb = {k: torch.stack([v, v]) for k, v in p.items()}
    batched = GMM(4, tol=1e-6, max_iter=500).fit(torch.stack([a, b]), init_params=pb)
    for i, x in enumerate((a, b)):
        single = GMM(4, tol=1e-6, max_iter=500).fit(x, init_params=p)
        assert int(batched.n_iter_[i]) == int(single.n_iter_)
        torch.testing.assert_close(batched.means[i], single.means, rtol=1e-10, atol=1e-12)
        torch.testing.assert_close(batched.covariances[i], single.covariances, rtol=1e-10, atol=1e-12)
    assert batched.n_iter_[0] != batched.n_iter_[1]  # stopped independently
    assert batched[1].means.shape == (4, 4)


def test_reproducible_with_seed(demo_points: torch.Tensor) -> None:
    g1 = GMM(6, seed=3).fit(demo_points)
    g2 = GMM(6, seed=3).fit(demo_points)
    torch.testing.assert_close(g1.means, g2.means, rtol=0, atol=0)


def test_n_init_keeps_best(demo_points: torch.Tensor) -> None:
    """``n_init = R`` keeps the best of its own R restarts. Those restarts are the members of a batch
    fit of R copies of the data with the same seed (one k-means++ draw per member / restart), so the
    batch fit gives each restart's log-likelihood; the multi-start fit must be no worse than the best."""
    r = 4
    restarts = GMM(8, seed=0, n_init=1).fit(demo_points.expand(r, -1, -1).contiguous()).lower_bound_
    assert restarts.shape == (r,) and float(restarts.max() - restarts.min()) > 1e-3  # distinct restarts
    multi = GMM(8, seed=0, n_init=r).fit(demo_points)
    best = float(restarts.max())
    assert float(multi.lower_bound_) >= best - 1e-9
    assert float(multi.score(demo_points)) >= best - 1e-6  # the kept parameters are that restart's


def test_variance_scaled_floor_keeps_submillimetre_structure() -> None:
    """Two clusters 0.5 mm apart with 0.1 mm scatter (metres): an absolute 1e-6 floor merges them."""
    g = torch.Generator().manual_seed(0)
    centres = torch.tensor([[0.5, 0.2, 0.1], [0.5005, 0.2, 0.1]], dtype=torch.float64)
    x = torch.cat([c + 1e-4 * torch.randn(300, 3, generator=g, dtype=torch.float64) for c in centres])
    rel = GMM(2, reg_covar=1e-6, seed=0).fit(x)
    assert torch.allclose(
        rel.covariances.diagonal(dim1=-2, dim2=-1), torch.full((2, 3), 1e-8, dtype=torch.float64), rtol=0.3
    )
    order = rel.means[:, 0].argsort()
    torch.testing.assert_close(rel.means[order], centres, atol=2e-5, rtol=0)
    absolute = GMM(2, reg_covar=1e-6, reg_scale="absolute", seed=0).fit(x)
    assert bool((absolute.covariances.diagonal(dim1=-2, dim2=-1) > 1e-6).all())  # flattened by the floor
    assert float(rel.score(x)) > float(absolute.score(x)) + 3.0


def test_float32_and_numpy_inputs(demo_points: torch.Tensor) -> None:
    g32 = GMM(4, seed=0).fit(demo_points.float())
    assert g32.means.dtype == torch.float32
    assert torch.isfinite(g32.log_prob(demo_points.float())).all()
    g64 = GMM(4, seed=0).fit(demo_points.numpy())
    assert g64.means.dtype == torch.float64


def test_sample_moments() -> None:
    gmm = GMM.from_params(
        torch.tensor([0.3, 0.7], dtype=torch.float64),
        torch.tensor([[0.0, 0.0], [3.0, 1.0]], dtype=torch.float64),
        torch.tensor([[[1.0, 0.3], [0.3, 0.5]], [[0.2, 0.0], [0.0, 0.1]]], dtype=torch.float64),
    )
    s = gmm.sample(40000, seed=1)
    assert s.shape == (40000, 2)
    torch.testing.assert_close(s.mean(0), torch.tensor([2.1, 0.7], dtype=torch.float64), atol=0.03, rtol=0)


def test_save_load_roundtrip(tmp_path, demo_points: torch.Tensor) -> None:
    gmm = GMM(3, seed=0).fit(demo_points)
    gmm.save(tmp_path / "g.pt")
    back = GMM.load(tmp_path / "g.pt")
    torch.testing.assert_close(back.covariances, gmm.covariances, rtol=0, atol=0)
    assert back.seed == 0 and back.n_components == 3
    torch.save({"format": "something else"}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not an lfd_torch GMM"):
        GMM.load(tmp_path / "bad.pt")


def test_log_prob_gradients_gradcheck() -> None:
    w = torch.tensor([0.4, 0.6], dtype=torch.float64)
    m = torch.tensor([[0.0, 0.1], [1.0, -0.5]], dtype=torch.float64, requires_grad=True)
    l_raw = torch.tensor(
        [[[1.0, 0.0], [0.2, 0.7]], [[0.5, 0.0], [-0.1, 0.9]]], dtype=torch.float64, requires_grad=True
    )
    x = torch.tensor([[0.3, 0.2], [0.9, -0.1], [2.0, 1.0]], dtype=torch.float64, requires_grad=True)

    def f(x, m, l_raw):
        cov = l_raw @ l_raw.transpose(-1, -2) + 1e-3 * torch.eye(2, dtype=torch.float64)
        return GMM.from_params(w, m, cov).log_prob(x)

    assert torch.autograd.gradcheck(f, (x, m, l_raw))


# ---------------------------------------------------------------- degenerate data and bad input
def test_duplicated_points_give_valid_model() -> None:
    x = torch.ones(50, 3, dtype=torch.float64)
    g = GMM(3, seed=0).fit(x)
    assert torch.isfinite(g.covariances).all() and torch.isfinite(g.log_prob(x)).all()
    assert bool((torch.linalg.eigvalsh(g.covariances) > 0).all())


def test_collinear_and_badly_scaled_data() -> None:
    g = torch.Generator().manual_seed(0)
    t = torch.rand(400, 1, generator=g, dtype=torch.float64)
    collinear = torch.cat([t, 2 * t, -t], -1)
    assert torch.isfinite(GMM(4, seed=0).fit(collinear).log_prob(collinear)).all()
    scaled = torch.cat([t * 1e6, torch.randn(400, 1, generator=g, dtype=torch.float64) * 1e-3], -1)
    for dtype in (torch.float64, torch.float32):
        gm = GMM(3, seed=0).fit(scaled.to(dtype))
        assert torch.isfinite(gm.log_prob(scaled.to(dtype))).all()


def test_bad_inputs_have_clear_errors(demo_points: torch.Tensor) -> None:
    with pytest.raises(ValueError, match="exceeds the number of samples"):
        GMM(10).fit(demo_points[:5])
    bad = demo_points.clone()
    bad[3, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN or inf"):
        GMM(2).fit(bad)
    with pytest.raises(ValueError, match=r"\(N, D\) or \(B, N, D\)"):
        GMM(2).fit(torch.zeros(5))
    g = GMM(2, seed=0).fit(demo_points)
    with pytest.raises(ValueError, match="features"):
        g.log_prob(torch.zeros(3, 5, dtype=torch.float64))
    with pytest.raises(ValueError, match="overlap"):
        g.predict(torch.zeros(3, 1), [0], [0, 1])
    with pytest.raises(RuntimeError, match="not fitted"):
        GMM(2).log_prob(demo_points)
    with pytest.raises(ValueError, match="sum to 1"):
        GMM.from_params([0.5, 0.6], torch.zeros(2, 2), torch.eye(2).expand(2, 2, 2))
    with pytest.raises(ValueError, match="positive definite"):
        GMM.from_params([0.5, 0.5], torch.zeros(2, 2), torch.zeros(2, 2, 2))


# ---------------------------------------------------------------- the covariance floor under scaling
SCALES = torch.tensor([1e4, 1.0, 1e-4], dtype=torch.float64)


def _scaled_back_error(fit_scaled: GMM | TPGMM, fit: GMM | TPGMM, s: torch.Tensor) -> dict[str, float]:
    """Largest relative differences between ``fit_scaled`` mapped back by ``1 / s`` and ``fit``:
    means in units of each component's standard deviation, covariances in units of
    ``sqrt(Sigma_dd Sigma_ee)``, weights relative."""
    sd = fit.covariances.diagonal(dim1=-2, dim2=-1).sqrt()
    means = (fit_scaled.means / s - fit.means) / sd
    covs = (fit_scaled.covariances / (s.unsqueeze(-1) * s.unsqueeze(-2)) - fit.covariances) / (
        sd.unsqueeze(-1) * sd.unsqueeze(-2)
    )
    return {
        "weights": float(((fit_scaled.weights - fit.weights) / fit.weights).abs().max()),
        "means": float(means.abs().max()),
        "covariances": float(covs.abs().max()),
    }


def test_floor_k1_is_sample_covariance_plus_relative_floor(demo_points: torch.Tensor) -> None:
    """K = 1: the covariance is the sample covariance plus ``reg_covar * Var[x_d]`` on each diagonal
    entry, also when the dimensions' scales differ by 1e8 (the smallest one is not inflated)."""
    x = demo_points[:, 1:] * SCALES
    g = GMM(1, reg_covar=1e-6).fit(x)
    sample = torch.cov(x.T, correction=0)
    expected = sample + 1e-6 * torch.diag(sample.diagonal())
    sd = sample.diagonal().sqrt()
    err = (g.covariances[0] - expected) / (sd.unsqueeze(-1) * sd)
    assert float(err.abs().max()) < 1e-9, err


def test_fit_of_scaled_data_is_scaled_fit_k1(demo_points: torch.Tensor) -> None:
    x = demo_points[:, 1:]
    err = _scaled_back_error(GMM(1).fit(x * SCALES), GMM(1).fit(x), SCALES)
    assert max(err.values()) < 1e-9, err
    # TP-GMM: every frame with its own scales
    xf = torch.stack([x, x.flip(-1) + 1.0])
    sf = torch.stack([SCALES, SCALES.flip(0) * 3.0]).unsqueeze(1)  # (J, 1, D)
    tp, tp_s = TPGMM(1).fit(xf), TPGMM(1).fit(xf * sf)
    err = _scaled_back_error(tp_s, tp, sf)
    assert max(err.values()) < 1e-9, err


def test_fit_of_scaled_data_is_scaled_fit_from_same_init(demo_points: torch.Tensor) -> None:
    """K = 3 from the same initial responsibilities (the initial parameters mapped by the scales):
    the same EM path, the same number of iterations, the scaled parameters."""
    x = demo_points[:, 1:]
    start = _two_iterations(x)
    init = {"weights": start.weights, "means": start.means, "covariances": start.covariances}
    init_s = {
        "weights": start.weights,
        "means": start.means * SCALES,
        "covariances": start.covariances * (SCALES.unsqueeze(-1) * SCALES),
    }
    fit = GMM(3, tol=1e-10, max_iter=500).fit(x, init_params=init)
    fit_s = GMM(3, tol=1e-10, max_iter=500).fit(x * SCALES, init_params=init_s)
    assert int(fit.n_iter_) == int(fit_s.n_iter_)
    err = _scaled_back_error(fit_s, fit, SCALES)
    assert max(err.values()) < 1e-9, err
    log_jacobian = float(SCALES.log().sum())
    assert abs(float(fit_s.lower_bound_) + log_jacobian - float(fit.lower_bound_)) < 1e-9 * abs(
        float(fit.lower_bound_)
    )


def _two_iterations(x: torch.Tensor) -> GMM:
    """A non-optimal starting point: two EM iterations from k-means++ (warning silenced)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return GMM(3, seed=0, max_iter=2).fit(x)


def test_floor_of_a_constant_dimension_is_relative_to_the_largest_variance(demo_points: torch.Tensor) -> None:
    """A constant column has no spread of its own: N copies of 0.1 give a variance of ~1e-34 (the
    rounding of the mean), and such a column is floored like an exactly constant one."""
    x = demo_points[:, 1:3].clone()
    top = float(x.var(0, correction=0).max())
    for value in (0.0, 0.1, 123.456):
        xc = torch.cat([x, torch.full((x.shape[0], 1), value, dtype=torch.float64)], -1)
        g = GMM(1, reg_covar=1e-6).fit(xc)
        assert abs(float(g.covariances[0, 2, 2]) / (1e-6 * top) - 1.0) < 1e-9
        torch.testing.assert_close(
            g.means[0, 2], torch.tensor(value, dtype=torch.float64), rtol=1e-15, atol=0
        )


def test_floor_of_a_subnormal_variance_is_relative_to_the_largest_variance(demo_points: torch.Tensor) -> None:
    """A spread of 1e-160 (variance ~1e-320, subnormal) counts as constant: a normal floor, no jitter."""
    x = demo_points[:, 1:3]
    top = float(x.var(0, correction=0).max())
    g = torch.Generator().manual_seed(0)
    xc = torch.cat([x, 1e-160 * torch.randn(x.shape[0], 1, generator=g, dtype=torch.float64)], -1)
    fit = GMM(1, reg_covar=1e-6).fit(xc)
    assert abs(float(fit.covariances[0, 2, 2]) / (1e-6 * top) - 1.0) < 1e-9
    assert int(torch.linalg.cholesky_ex(fit.covariances).info.max()) == 0
