"""Resampling to N points (linear, batched, lengths, time stamps) and phase / decaying variables."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from lfd_torch.align import (
    DEFAULT_ALPHA,
    decaying_variable,
    phase,
    phase_from_decaying,
    phase_from_times,
    resample,
    resample_quaternions,
)
from lfd_torch.geometry import quat_exp, random_quat

F64 = torch.float64


def test_resample_linear_data_is_exact_and_matches_numpy():
    t = torch.linspace(0, 1, 37, dtype=F64)
    x = torch.stack((2 * t + 1, -t), -1)  # linear in the index
    y = resample(x, 101)
    s = torch.linspace(0, 1, 101, dtype=F64)
    assert torch.allclose(y, torch.stack((2 * s + 1, -s), -1), atol=1e-12)
    rng = np.random.default_rng(0)
    z = rng.standard_normal((3, 50, 4))
    out = resample(torch.from_numpy(z), 23)
    grid = np.linspace(0, 49, 23)
    for b in range(3):
        for d in range(4):
            assert np.allclose(out[b, :, d].numpy(), np.interp(grid, np.arange(50), z[b, :, d]))
    assert torch.equal(resample(x, 37), x)  # same N: unchanged
    assert resample(x, 1).shape == (1, 2)


def test_resample_padded_lengths_and_times():
    rng = np.random.default_rng(1)
    seqs = [rng.standard_normal((n, 2)) for n in (10, 4, 7)]
    X = torch.zeros(3, 10, 2, dtype=F64)
    for m, s in enumerate(seqs):
        X[m, : len(s)] = torch.from_numpy(s)
    Y = resample(X, 16, lengths=torch.tensor([10, 4, 7]))
    for m, s in enumerate(seqs):
        assert torch.allclose(Y[m], resample(torch.from_numpy(s), 16), atol=1e-12)
    # time stamps: equally spaced in time, not in index
    times = torch.tensor([0.0, 0.1, 0.5, 0.6, 2.0], dtype=F64)
    x = torch.stack((times, times**2), -1)
    y = resample(x, 9, times=times)
    tq = torch.linspace(0, 2, 9, dtype=F64)
    assert torch.allclose(y[:, 0], tq, atol=1e-12)
    expect = np.interp(tq.numpy(), times.numpy(), (times**2).numpy())
    assert np.allclose(y[:, 1].numpy(), expect)
    # padded + times together
    tp = torch.stack((times, torch.tensor([0.0, 1.0, 2.0, 2.0, 2.0], dtype=F64)))
    xp = torch.stack((x, x))
    yp = resample(xp, 9, lengths=torch.tensor([5, 3]), times=tp)
    assert torch.allclose(yp[1], resample(x[:3], 9, times=tp[1, :3]), atol=1e-12)


def test_resample_gradients_and_float32():
    x = torch.randn(2, 8, 3, dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a: resample(a, 13), (x,))
    y = resample(torch.randn(8, 3), 5)
    assert y.dtype == torch.float32


def test_resample_quaternions_stay_unit_and_continuous():
    eta = torch.linspace(0, 1.2, 40, dtype=F64)[:, None] * torch.tensor([0.1, 0.6, 0.3], dtype=F64)
    q = quat_exp(eta)
    flips = torch.where(torch.rand(40, 1, generator=torch.Generator().manual_seed(0)) < 0.5, -1.0, 1.0)
    r = resample_quaternions(q * flips.to(F64), 100)
    assert torch.allclose(r.norm(dim=-1), torch.ones(100, dtype=F64))
    assert bool(((r[1:] * r[:-1]).sum(-1) > 0.99).all())
    ref = quat_exp(torch.linspace(0, 1.2, 100, dtype=F64)[:, None] * torch.tensor([0.1, 0.6, 0.3], dtype=F64))
    assert float(((r * ref).sum(-1).abs() - 1).abs().max()) < 1e-4
    with pytest.raises(ValueError, match=r"\(\.\.\., T, 4\)"):
        resample_quaternions(random_quat(5)[:, :3], 3)


@given(st.integers(1, 20), st.integers(1, 30), st.integers(0, 1000))
def test_property_resample_bounds_and_endpoints(T, n, seed):
    x = torch.randn(2, T, 3, generator=torch.Generator().manual_seed(seed), dtype=F64)
    y = resample(x, n)
    assert y.shape == (2, n, 3)
    assert torch.equal(y[:, 0], x[:, 0])
    if n > 1:
        assert torch.allclose(y[:, -1], x[:, -1])
    assert bool((y <= x.amax(1, keepdim=True) + 1e-12).all() and (y >= x.amin(1, keepdim=True) - 1e-12).all())


def test_resample_bad_inputs():
    with pytest.raises(ValueError, match=r"\(\.\.\., T, D\)"):
        resample(torch.zeros(5), 3)
    with pytest.raises(ValueError, match="positive integer"):
        resample(torch.zeros(5, 2), 0)
    with pytest.raises(ValueError, match="NaN"):
        resample(torch.full((5, 2), float("nan")), 3)
    with pytest.raises(ValueError, match=r"lengths must have shape \(2,\)"):
        resample(torch.zeros(2, 5, 2), 3, lengths=torch.tensor([5]))
    with pytest.raises(ValueError, match=r"lengths must lie in \[1, 5\]"):
        resample(torch.zeros(2, 5, 2), 3, lengths=torch.tensor([5, 6]))
    with pytest.raises(ValueError, match="non-decreasing"):
        resample(torch.zeros(5, 2), 3, times=torch.tensor([0.0, 2, 1, 3, 4]))
    with pytest.raises(ValueError, match=r"times must have shape \(5,\)"):
        resample(torch.zeros(5, 2), 3, times=torch.zeros(4))


def test_phase_and_decaying_variable():
    p = phase(11, dtype=F64)
    assert p[0] == 0 and p[-1] == 1 and torch.allclose(p.diff(), torch.full((10,), 0.1, dtype=F64))
    assert torch.equal(phase(1), torch.zeros(1))
    x = decaying_variable(11, dtype=F64)
    assert x[0] == 1 and abs(float(x[-1]) - 0.01) < 1e-12  # default alpha = ln 100
    assert abs(DEFAULT_ALPHA - math.log(100)) < 1e-15
    assert bool((x.diff() < 0).all())
    xn = decaying_variable(11, normalize=True, dtype=F64)
    assert abs(float(xn[0]) - 1) < 1e-12 and abs(float(xn[-1])) < 1e-12
    for norm in (False, True):
        for alpha in (1.0, 4.0, DEFAULT_ALPHA):
            v = decaying_variable(p, alpha=alpha, normalize=norm)
            assert torch.allclose(phase_from_decaying(v, alpha=alpha, normalize=norm), p, atol=1e-12)
    t = torch.tensor([[2.0, 2.5, 4.0], [0.0, 1.0, 3.0]], dtype=F64)
    assert torch.allclose(phase_from_times(t), torch.tensor([[0.0, 0.25, 1.0], [0.0, 1 / 3, 1.0]], dtype=F64))
    with pytest.raises(ValueError, match="alpha"):
        decaying_variable(5, alpha=0.0)
    with pytest.raises(ValueError, match="t_end > t_0"):
        phase_from_times(torch.ones(3))
    with pytest.raises(ValueError, match="positive integer"):
        phase(0)
