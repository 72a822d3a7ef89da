"""DynamicsGP: parity with scikit-learn and gpytorch at fixed hyper-parameters, fitting, errors, gradients,
save / load."""

from __future__ import annotations

import gpytorch
import numpy as np
import pytest
import torch
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as C

from lfd_torch.gp import DynamicsGP


def _data(n=60, d_in=4, d_out=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d_in)) * np.array([1.0, 3.0, 0.2, 10.0])[:d_in]
    Y = rng.normal(size=(n, d_out)) * np.array([1.0, 0.01, 50.0])[:d_out] + np.array([0.0, 3.0, -7.0])[:d_out]
    ls = rng.uniform(0.3, 3.0, size=(d_out, d_in))
    os_ = rng.uniform(0.5, 2.0, size=d_out)
    noise = rng.uniform(0.01, 0.2, size=d_out)
    return X, Y, ls, os_, noise, rng


def _sklearn(X, Y, ls, os_, noise):
    return [
        GaussianProcessRegressor(
            C(os_[j], "fixed") * RBF(ls[j], "fixed"), alpha=noise[j], optimizer=None
        ).fit(X, Y[:, j])
        for j in range(Y.shape[1])
    ]


def test_fixed_hyperparameters_match_sklearn_mean_exact_variance_and_lml():
    X, Y, ls, os_, noise, rng = _data()
    Q = rng.normal(size=(25, 4)) * np.array([1.0, 3.0, 0.2, 10.0])
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise)
    mean, var = gp.predict(torch.as_tensor(Q))
    sks = _sklearn(X, Y, ls, os_, noise)
    lml = 0.0
    for j, sk in enumerate(sks):
        mu, sd = sk.predict(Q, return_std=True)
        np.testing.assert_allclose(mean[:, j].numpy(), mu, rtol=0, atol=1e-6 * max(1.0, np.abs(mu).max()))
        np.testing.assert_allclose(var[:, j].numpy(), sd**2, rtol=0, atol=1e-6 * os_[j])
        lml += sk.log_marginal_likelihood_value_
    assert gp.log_marginal_likelihood() == pytest.approx(lml, abs=1e-6)
    # at the training inputs too (variance near 0, clamped non-negative)
    m_tr, v_tr = gp.predict(torch.as_tensor(X))
    assert bool((v_tr >= 0).all())
    for j, sk in enumerate(sks):
        np.testing.assert_allclose(
            m_tr[:, j].numpy(), sk.predict(X), atol=1e-6 * max(1.0, np.abs(Y[:, j]).max())
        )
    np.testing.assert_allclose(gp.lengthscale.numpy(), ls, rtol=1e-12)
    np.testing.assert_allclose(gp.outputscale.numpy(), os_, rtol=1e-12)
    np.testing.assert_allclose(gp.noise.numpy(), noise, rtol=1e-12)


def test_standardised_model_is_sklearn_on_standardised_data_in_y_units():
    X, Y, ls, os_, noise, rng = _data(seed=1)
    Q = X[:7] + 0.1
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise, standardize=True)
    mx, sx, my, sy = X.mean(0), X.std(0, ddof=1), Y.mean(0), Y.std(0, ddof=1)
    sks = _sklearn((X - mx) / sx, (Y - my) / sy, ls, os_, noise)
    mean, var = gp.predict(torch.as_tensor(Q))
    lml = 0.0
    for j, sk in enumerate(sks):
        mu, sd = sk.predict((Q - mx) / sx, return_std=True)
        np.testing.assert_allclose(mean[:, j].numpy(), my[j] + sy[j] * mu, atol=1e-6 * sy[j])
        np.testing.assert_allclose(var[:, j].numpy(), (sy[j] * sd) ** 2, atol=1e-6 * sy[j] ** 2)
        lml += sk.log_marginal_likelihood_value_ - len(X) * np.log(sy[j])  # change of variables
    assert gp.log_marginal_likelihood() == pytest.approx(lml, abs=1e-6)


def test_cached_cross_covariance_and_lml_equal_gpytorch():
    X, Y, ls, os_, noise, rng = _data(seed=2)
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise)
    Q = torch.as_tensor(rng.normal(size=(9, 4)))
    k = gp._gp.covar_module
    with torch.no_grad():
        ref = k(Q.expand(3, 9, 4), torch.as_tensor(X).expand(3, 60, 4)).to_dense()
        ours = gp._cross_covariance(Q, gp._cache)
        torch.testing.assert_close(ours, ref, rtol=1e-10, atol=1e-12)
        gp._gp.train()
        gp._lik.train()
        mll = gpytorch.mlls.ExactMarginalLogLikelihood(gp._lik, gp._gp)
        xb, yb = gp._gp.train_inputs[0], gp._gp.train_targets
        with gpytorch.settings.max_cholesky_size(10**9):
            ref_lml = float((mll(gp._gp(xb), yb) * len(X)).sum())
    assert gp.log_marginal_likelihood() == pytest.approx(ref_lml, abs=1e-6)


def test_fit_recovers_a_known_function_and_its_noise():
    rng = np.random.default_rng(3)
    X = rng.uniform(-3, 3, size=(200, 2))
    f = np.stack([np.sin(X[:, 0]) * np.cos(0.5 * X[:, 1]), 0.3 * X[:, 0] ** 2 - X[:, 1]], axis=1)
    sd = np.array([0.05, 0.1])
    Y = f + sd * rng.standard_normal(f.shape)
    gp = DynamicsGP().fit(X, Y)
    assert gp.fit_info["evaluations"] > 1 and not gp.fit_info["failed"] and not gp.fit_info["warm"]
    Q = rng.uniform(-2.5, 2.5, size=(300, 2))
    fq = np.stack([np.sin(Q[:, 0]) * np.cos(0.5 * Q[:, 1]), 0.3 * Q[:, 0] ** 2 - Q[:, 1]], axis=1)
    mean, var = gp.predict(torch.as_tensor(Q))
    rmse = np.sqrt(((mean.numpy() - fq) ** 2).mean(0))
    assert (rmse < 0.5 * sd).all(), rmse  # the latent function, better than the noise
    # noise variance recovered in Y units (standardised noise x std^2) within a factor 1.5
    noise_y = gp.noise.numpy() * Y.std(0, ddof=1) ** 2
    assert (noise_y / sd**2 > 1 / 1.5).all() and (noise_y / sd**2 < 1.5).all(), noise_y / sd**2
    # the latent error lies inside the predicted band for most points
    z = np.abs(mean.numpy() - fq) / np.sqrt(var.numpy())
    assert (z < 3).mean() > 0.95


def test_refit_is_warm_started_and_zero_iterations_keep_the_hyperparameters():
    X, Y, *_ = _data(n=80, d_out=2)
    gp = DynamicsGP(iterations=30).fit(X, Y)
    ls = gp.lengthscale
    gp.fit(X[5:], Y[5:], iterations=0)
    assert gp.fit_info["warm"] and gp.n_fits == 2 and gp.n_train == 75
    torch.testing.assert_close(gp.lengthscale, ls, rtol=0, atol=0)
    before = gp.log_marginal_likelihood()
    gp.fit(X[5:], Y[5:])
    assert gp.fit_info["iterations"] == gp.warm_iterations
    assert gp.log_marginal_likelihood() >= before - 1e-9


def test_bad_input_raises_clear_errors():
    X, Y, ls, os_, noise, _ = _data()
    with pytest.raises(ValueError, match="X contains NaN"):
        DynamicsGP().fit(np.where(np.arange(60)[:, None] == 3, np.nan, X), Y)
    with pytest.raises(ValueError, match="Y contains NaN or inf"):
        DynamicsGP().fit(X, np.full_like(Y, np.inf))
    with pytest.raises(ValueError, match="same number of rows"):
        DynamicsGP().fit(X, Y[:-1])
    with pytest.raises(ValueError, match="2-d array"):
        DynamicsGP().fit(X[:, 0], Y)
    with pytest.raises(ValueError, match="at least 2 training points"):
        DynamicsGP().fit(X[:1], Y[:1])
    with pytest.raises(RuntimeError, match="no data yet"):
        DynamicsGP().predict(torch.zeros(3, 4))
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., m, 4\)"):
        gp.predict(torch.zeros(3, 5))
    with pytest.raises(ValueError, match="NaN"):
        gp.predict(torch.full((2, 4), float("nan")))
    with pytest.raises(ValueError, match="maps 4 -> 3"):
        gp.fit(X[:, :3], Y)
    with pytest.raises(ValueError, match=r"lengthscale must have shape \(3, 4\)"):
        DynamicsGP.from_hyperparameters(X, Y, ls.T, os_, noise)
    with pytest.raises(ValueError, match="noise must be finite and > 0"):
        DynamicsGP.from_hyperparameters(X, Y, ls, os_, -noise)
    with pytest.raises(ValueError, match="min_noise"):
        DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise * 1e-9)


def test_gradients_through_predict_with_respect_to_inputs():
    X, Y, ls, os_, noise, rng = _data(n=30)
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise)
    Q = torch.as_tensor(rng.normal(size=(5, 4)), dtype=torch.float64).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda q: gp.predict(q)[0], (Q,))
    assert torch.autograd.gradcheck(lambda q: gp.predict(q)[1], (Q,))
    mean, _ = gp.predict(Q)
    mean.sum().backward()
    assert Q.grad is not None and torch.isfinite(Q.grad).all() and Q.grad.abs().sum() > 0


def test_predict_follows_the_query_dtype_and_leading_dims():
    X, Y, ls, os_, noise, rng = _data(n=30)
    gp = DynamicsGP.from_hyperparameters(X, Y, ls, os_, noise)
    Q = torch.as_tensor(rng.normal(size=(2, 5, 4)))
    m64, v64 = gp.predict(Q)
    m32, v32 = gp.predict(Q.float())
    assert m32.dtype == torch.float32 and m64.shape == (2, 5, 3) and v64.shape == (2, 5, 3)
    torch.testing.assert_close(m32, m64.float())
    flat, _ = gp.predict(Q.reshape(10, 4))
    torch.testing.assert_close(flat.reshape(2, 5, 3), m64, rtol=0, atol=0)
    torch.testing.assert_close(gp.predict_mean(Q), m64, rtol=0, atol=0)


def test_save_load_round_trip_is_exact_and_weights_only(tmp_path):
    X, Y, *_ = _data(n=50, d_out=2)
    gp = DynamicsGP(iterations=20).fit(X, Y)
    path = gp.save(tmp_path / "gp.pt")
    torch.load(path, weights_only=True)  # loadable without pickled code
    back = DynamicsGP.load(path)
    Q = torch.as_tensor(X[:10] + 0.05)
    for a, b in zip(gp.predict(Q), back.predict(Q), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert back.log_marginal_likelihood() == gp.log_marginal_likelihood()
    assert back.n_fits == gp.n_fits and back.standardize and back.warm_iterations == gp.warm_iterations
    # a warm refit after loading continues exactly as the original model does
    gp.fit(X[3:], Y[3:])
    back.fit(X[3:], Y[3:])
    torch.testing.assert_close(gp.lengthscale, back.lengthscale, rtol=0, atol=0)
    with pytest.raises(ValueError, match="not a DynamicsGP state"):
        DynamicsGP.from_state({"format": "x"})
