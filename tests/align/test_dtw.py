"""DTW: parity with tslearn (cost and path, band, unequal lengths, ties), gradients, soft-DTW, warping."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from tslearn.metrics import dtw_path
from tslearn.metrics import soft_dtw as tslearn_soft_dtw

from lfd_torch.align import dtw, dtw_align, dtw_medoid, soft_dtw, warp_to_reference

F64 = torch.float64


def random_walks(rng: np.random.Generator, lengths, d: int) -> list[np.ndarray]:
    return [rng.standard_normal((int(n), d)).cumsum(0) for n in lengths]


def tslearn_kw(band):
    return {} if band is None else {"global_constraint": "sakoe_chiba", "sakoe_chiba_radius": band}


@pytest.mark.parametrize("backend", ["torch", "tslearn"])
@pytest.mark.parametrize("band", [None, 0, 2, 8])
def test_parity_with_tslearn_unequal_lengths(backend, band):
    rng = np.random.default_rng(0)
    demos = random_walks(rng, rng.integers(15, 45, size=6), 3)
    ref = random_walks(rng, [30], 3)[0]
    res = dtw(demos, ref, band=band, backend=backend)
    assert res.cost.shape == (6,) and len(res.paths) == 6
    for m, d in enumerate(demos):
        p, c = dtw_path(d, ref, **tslearn_kw(band))
        assert np.array_equal(res.paths[m].numpy(), np.asarray(p)), f"path of demo {m}"
        assert abs(float(res.cost[m]) - c) <= 1e-9 * max(1.0, c)
        assert abs(float(res.cost_sq[m]) - c**2) <= 1e-9 * max(1.0, c**2)


def test_padded_tensor_with_lengths_and_single_demo():
    rng = np.random.default_rng(1)
    demos = random_walks(rng, [20, 12, 17], 2)
    ref = random_walks(rng, [15], 2)[0]
    X = torch.zeros(3, 20, 2, dtype=F64)
    for m, d in enumerate(demos):
        X[m, : len(d)] = torch.from_numpy(d)
    a = dtw(X, ref, lengths=[20, 12, 17], backend="torch")
    b = dtw(demos, ref, backend="torch")
    for pa, pb in zip(a.paths, b.paths, strict=True):
        assert torch.equal(pa, pb)
    assert torch.equal(a.lengths, torch.tensor([20, 12, 17]))
    one = dtw(torch.from_numpy(demos[0]), ref)
    assert one.cost.shape == (1,) and torch.allclose(one.cost, a.cost[:1])


@given(
    st.lists(st.lists(st.integers(-2, 2), min_size=1, max_size=9), min_size=1, max_size=4),
    st.lists(st.integers(-2, 2), min_size=1, max_size=9),
    st.one_of(st.none(), st.integers(0, 4)),
)
def test_property_ties_resolved_like_tslearn(demo_vals, ref_vals, band):
    """Small integer sequences: many exact ties; the torch DP must break them exactly like tslearn."""
    demos = [np.asarray(v, dtype=np.float64)[:, None] for v in demo_vals]
    ref = np.asarray(ref_vals, dtype=np.float64)[:, None]
    res = dtw(demos, ref, band=band, backend="torch")
    for m, d in enumerate(demos):
        p, c = dtw_path(d, ref, **tslearn_kw(band))
        assert np.array_equal(res.paths[m].numpy(), np.asarray(p))
        assert abs(float(res.cost[m]) - c) < 1e-9


@given(st.integers(1, 12), st.integers(1, 12), st.integers(1, 3), st.integers(0, 10_000))
def test_property_path_is_valid_monotone_and_optimal(n, r, d, seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, d))
    y = rng.standard_normal((r, d))
    res = dtw(x, y, backend="torch")
    p = res.paths[0]
    assert tuple(p[0].tolist()) == (0, 0) and tuple(p[-1].tolist()) == (n - 1, r - 1)
    steps = p[1:] - p[:-1]
    assert bool(((steps >= 0) & (steps <= 1)).all()) and bool((steps.sum(-1) >= 1).all())
    # a brute-force DP in numpy gives the same optimum
    C = ((x[:, None] - y[None]) ** 2).sum(-1)
    G = np.full((n + 1, r + 1), np.inf)
    G[0, 0] = 0
    for i in range(n):
        for j in range(r):
            G[i + 1, j + 1] = C[i, j] + min(G[i, j], G[i, j + 1], G[i + 1, j])
    assert abs(float(res.cost_sq[0]) - G[n, r]) < 1e-9 * max(1.0, G[n, r])


def test_identical_and_time_warped_copies():
    t = torch.linspace(0, 1, 200, dtype=F64)
    ref = torch.stack((torch.sin(6 * t), torch.cos(4 * t), t), -1)
    warped_t = t**1.5  # same curve, different timing
    demo = torch.stack((torch.sin(6 * warped_t), torch.cos(4 * warped_t), warped_t), -1)
    res = dtw(torch.stack((ref, demo)), ref)
    assert float(res.cost[0]) == 0.0
    assert len(res.paths[0]) == 200
    aligned, _ = dtw_align(torch.stack((ref, demo)), ref)
    assert aligned.shape == (2, 200, 3)
    assert float((aligned[1] - ref).abs().max()) < 0.05  # the warped copy lands on the reference
    assert float((demo - ref).abs().max()) > 0.3  # it was far off before


def test_dtw_align_warps_other_features_and_is_differentiable():
    rng = np.random.default_rng(2)
    demos = [torch.from_numpy(d) for d in random_walks(rng, [25, 31], 2)]
    extra = [torch.cat((d, d.sum(-1, keepdim=True)), -1).requires_grad_(True) for d in demos]
    ref = demos[0]
    aligned, res = dtw_align(demos, ref, features=extra)
    assert aligned.shape == (2, 25, 3)
    aligned.sum().backward()
    assert all(torch.isfinite(e.grad).all() for e in extra)
    # warp_to_reference averages the samples matched to each reference step
    manual = torch.zeros(25, 3, dtype=F64)
    count = torch.zeros(25, dtype=F64)
    for i, j in res.paths[1].tolist():
        manual[j] += extra[1].detach()[i]
        count[j] += 1
    assert torch.allclose(aligned[1].detach(), manual / count[:, None])
    assert torch.allclose(warp_to_reference(extra, res.paths, 25).detach(), aligned.detach())


def test_cost_gradient_flows_to_demos_and_reference():
    rng = np.random.default_rng(3)
    x = torch.from_numpy(rng.standard_normal((3, 12, 2))).requires_grad_(True)
    y = torch.from_numpy(rng.standard_normal((10, 2))).requires_grad_(True)
    res = dtw(x, y, backend="torch")
    res.cost_sq.sum().backward()
    assert torch.isfinite(x.grad).all() and torch.isfinite(y.grad).all() and float(y.grad.abs().sum()) > 0
    # float32 in, float32 out; same path as float64
    r32 = dtw(x.detach().float(), y.detach().float(), backend="torch")
    assert r32.cost.dtype == torch.float32
    assert all(torch.equal(a, b) for a, b in zip(r32.paths, res.paths, strict=True))


@pytest.mark.parametrize("gamma", [0.01, 0.5, 2.0])
def test_soft_dtw_matches_tslearn_and_gradcheck(gamma):
    rng = np.random.default_rng(4)
    demos = random_walks(rng, [9, 14, 11], 2)
    ref = random_walks(rng, [10], 2)[0]
    v = soft_dtw([torch.from_numpy(d) for d in demos], ref, gamma=gamma)
    for m, d in enumerate(demos):
        expect = tslearn_soft_dtw(d, ref, gamma=gamma)
        assert abs(float(v[m]) - expect) <= 1e-8 * max(1.0, abs(expect))
    x = torch.from_numpy(demos[1][:6]).requires_grad_(True)
    y = torch.from_numpy(ref[:5]).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b: soft_dtw(a, b, gamma=gamma), (x, y))


def test_soft_dtw_tends_to_dtw():
    rng = np.random.default_rng(5)
    x, y = (torch.from_numpy(a) for a in random_walks(rng, [20, 16], 3))
    hard = dtw(x, y).cost_sq
    assert torch.allclose(soft_dtw(x, y, gamma=1e-4), hard, rtol=1e-3)


def test_bad_inputs():
    ref = torch.zeros(5, 3)
    with pytest.raises(ValueError, match=r"D = 2 features but the demos have D = 3"):
        dtw(torch.zeros(2, 5, 3), torch.zeros(5, 2))
    with pytest.raises(ValueError, match=r"\(M, T, D\)"):
        dtw(torch.zeros(2, 2, 5, 3), ref)
    with pytest.raises(ValueError, match="NaN"):
        dtw(torch.full((1, 4, 3), float("nan")), ref)
    with pytest.raises(ValueError, match="NaN"):
        dtw(torch.zeros(1, 4, 3), torch.full((5, 3), float("inf")))
    with pytest.raises(ValueError, match="band"):
        dtw(torch.zeros(1, 4, 3), ref, band=-1)
    with pytest.raises(ValueError, match="backend"):
        dtw(torch.zeros(1, 4, 3), ref, backend="cuda-magic")
    with pytest.raises(ValueError, match=r"lengths must hold 2 integers in \[1, 4\]"):
        dtw(torch.zeros(2, 4, 3), ref, lengths=[4, 7])
    with pytest.raises(ValueError, match=r"demos\[1\] has shape"):
        dtw([torch.zeros(4, 3), torch.zeros(4, 2)], ref)
    with pytest.raises(ValueError, match="gamma"):
        soft_dtw(torch.zeros(1, 4, 3), ref, gamma=0.0)


def test_medoid_reference_is_not_the_outlier():
    t = torch.linspace(0, 1, 60, dtype=F64)
    curves = [torch.stack((torch.sin(5 * t**p), t**p), -1) for p in (0.8, 1.0, 1.25)]
    outlier = torch.stack((torch.cos(9 * t), -t), -1)
    demos = [curves[0], outlier, curves[1], curves[2][:50]]
    assert dtw_medoid(demos, backend="torch") in (0, 2, 3)
    assert dtw_medoid(demos, backend="torch") == dtw_medoid(demos, backend="tslearn")
