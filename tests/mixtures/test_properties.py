"""Property tests (hypothesis): no NaN leaves a model, valid parameters on arbitrary data, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lfd_torch import GMM, TPGMM

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False, width=64)


@given(
    data=arrays(np.float64, st.tuples(st.integers(6, 60), st.integers(1, 4)), elements=finite),
    k=st.integers(1, 5),
    scale=st.sampled_from([1e-6, 1.0, 1e6]),
)
@example(  # found by hypothesis: variances 1e-13, 1e-19 and 1e-230, two dimensions perfectly correlated
    data=np.array([[1.0, 3.2e-109, 0.0]] + [[3.2e-109] * 3] * 5), k=1, scale=1e-6
)
def test_fit_gives_valid_model(data: np.ndarray, k: int, scale: float) -> None:
    x = torch.from_numpy(data * scale)
    k = min(k, x.shape[0])
    g = GMM(k, seed=0, max_iter=30).fit(x)
    assert torch.isfinite(g.weights).all() and torch.isfinite(g.means).all()
    assert torch.isfinite(g.covariances).all()
    torch.testing.assert_close(g.weights.sum(), torch.tensor(1.0, dtype=torch.float64))
    # positive definite: Cholesky without jitter, and positive eigenvalues of the correlation-normalised
    # covariance (positive definiteness is invariant to diagonal scaling; eigvalsh of the raw matrix
    # resolves no eigenvalue below ~1e-16 of the largest, and the per-dimension floor keeps variances
    # down to 1.5e-154 of the largest)
    assert int(torch.linalg.cholesky_ex(g.covariances).info.max()) == 0
    sd = g.covariances.diagonal(dim1=-2, dim2=-1).sqrt()
    assert bool((torch.linalg.eigvalsh(g.covariances / (sd.unsqueeze(-1) * sd.unsqueeze(-2))) > 0).all())
    assert torch.isfinite(g.log_prob(x)).all()
    if x.shape[1] > 1:
        mean, cov = g.predict(x[:, :1], [0], list(range(1, x.shape[1])))
        assert torch.isfinite(mean).all() and torch.isfinite(cov).all()


@given(
    data=arrays(
        np.float64, st.tuples(st.integers(2, 3), st.integers(8, 40), st.integers(2, 3)), elements=finite
    ),
    k=st.integers(1, 3),
)
def test_tpgmm_fit_and_predict_finite(data: np.ndarray, k: int) -> None:
    x = torch.from_numpy(data)
    tp = TPGMM(k, seed=0, max_iter=30).fit(x)
    j, _, d = x.shape
    a = torch.eye(d, dtype=torch.float64).repeat(j, 1, 1)
    b = torch.zeros(j, d, dtype=torch.float64)
    for fusion in ("components", "outputs"):
        mean, cov = tp.predict(x[0, :5, :1], a, b, [0], list(range(1, d)), fusion=fusion)
        assert torch.isfinite(mean).all() and torch.isfinite(cov).all()


@given(bad=st.sampled_from([float("nan"), float("inf"), -float("inf")]), row=st.integers(0, 9))
def test_non_finite_input_is_named(bad: float, row: int) -> None:
    x = torch.randn(10, 2, dtype=torch.float64)
    x[row, 1] = bad
    with pytest.raises(ValueError, match="X contains 1 NaN or inf"):
        GMM(2).fit(x)
    g = GMM(2, seed=0).fit(torch.randn(10, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="x_in contains"):
        g.predict(x[:, 1:2], [0], [1])


@given(shape=st.sampled_from([(3,), (2, 3, 4, 5), (0, 2, 2, 2, 2)]))
def test_wrong_shapes_are_named(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match="must have shape"):
        GMM(1).fit(torch.zeros(shape))
    with pytest.raises(ValueError, match="must have shape"):
        TPGMM(1).fit(torch.zeros(shape[:2]))


@given(
    exponents=st.lists(st.integers(-6, 6), min_size=3, max_size=3),
    seed=st.integers(0, 2**16),
)
def test_k1_fit_is_scale_equivariant(exponents: list[int], seed: int) -> None:
    """A fit of data scaled per dimension (by up to 1e12 between dimensions) is the scaled fit."""
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(50, 3, generator=g, dtype=torch.float64) @ torch.randn(
        3, 3, generator=g, dtype=torch.float64
    )
    s = torch.tensor([10.0**e for e in exponents], dtype=torch.float64)
    fit, fit_s = GMM(1).fit(x), GMM(1).fit(x * s)
    sd = fit.covariances[0].diagonal().sqrt()
    err = (fit_s.covariances[0] / (s.unsqueeze(-1) * s) - fit.covariances[0]) / (sd.unsqueeze(-1) * sd)
    assert float(err.abs().max()) < 1e-9
    torch.testing.assert_close(fit_s.means[0] / s, fit.means[0], rtol=0, atol=1e-9 * float(sd.min()))
