"""Unit quaternions: algebra vs scipy, log / exp round trips (identity, pi), gradients, chordal mean."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfd_torch.geometry import (
    exp_map,
    log_map,
    matrix_to_quat,
    quat_align,
    quat_angle,
    quat_canonical,
    quat_conj,
    quat_exp,
    quat_from_xyzw,
    quat_identity,
    quat_left_matrix,
    quat_log,
    quat_make_continuous,
    quat_mean,
    quat_mul,
    quat_normalize,
    quat_right_matrix,
    quat_rotate,
    quat_to_matrix,
    quat_to_rotvec,
    quat_to_xyzw,
    random_quat,
    rotvec_to_quat,
)

F64 = torch.float64


def gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def axis_angle(axis, angle, dtype=F64) -> torch.Tensor:
    axis = torch.as_tensor(axis, dtype=dtype)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    angle = torch.as_tensor(angle, dtype=dtype)
    return torch.cat((torch.cos(angle / 2)[..., None], torch.sin(angle / 2)[..., None] * axis), -1)


def scipy_rot(q: torch.Tensor) -> Rotation:
    return Rotation.from_quat(quat_to_xyzw(q).detach().numpy())


# ------------------------------------------------------------------------------------------------
# algebra and conventions, checked against scipy (the one xyzw conversion place included)
# ------------------------------------------------------------------------------------------------


def test_xyzw_conversion_matches_scipy_order():
    q = random_quat(50, generator=gen(), dtype=F64)
    r = scipy_rot(q)
    back = quat_from_xyzw(torch.from_numpy(r.as_quat()))
    assert torch.allclose(quat_align(back, q), q, atol=1e-12)
    assert torch.equal(quat_from_xyzw(quat_to_xyzw(q)), q)
    assert torch.equal(quat_to_xyzw(torch.tensor([1.0, 2, 3, 4])), torch.tensor([2.0, 3, 4, 1]))


def test_product_matrix_and_rotation_match_scipy():
    p = random_quat(100, generator=gen(1), dtype=F64)
    q = random_quat(100, generator=gen(2), dtype=F64)
    # Hamilton product = composition (p applied after q)
    pq = quat_mul(p, q)
    ref = (scipy_rot(p) * scipy_rot(q)).as_matrix()
    assert np.abs(quat_to_matrix(pq).numpy() - ref).max() < 1e-12
    assert np.abs(quat_to_matrix(q).numpy() - scipy_rot(q).as_matrix()).max() < 1e-12
    v = torch.randn(100, 3, generator=gen(3), dtype=F64)
    assert torch.allclose(quat_rotate(q, v), torch.from_numpy(scipy_rot(q).apply(v.numpy())), atol=1e-12)
    # conjugate is the inverse
    assert torch.allclose(quat_mul(q, quat_conj(q)), quat_identity(100, dtype=F64), atol=1e-12)


def test_left_right_matrices():
    p = random_quat(20, generator=gen(4), dtype=F64)
    q = random_quat(20, generator=gen(5), dtype=F64)
    assert torch.allclose((quat_left_matrix(q) @ p[..., None])[..., 0], quat_mul(q, p), atol=1e-12)
    assert torch.allclose((quat_right_matrix(q) @ p[..., None])[..., 0], quat_mul(p, q), atol=1e-12)
    L = quat_left_matrix(q)
    assert torch.allclose(L.transpose(-1, -2), quat_left_matrix(quat_conj(q)), atol=1e-12)
    assert torch.allclose(L @ L.transpose(-1, -2), torch.eye(4, dtype=F64).expand(20, 4, 4), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 0.5, 2.0, math.pi - 1e-7, math.pi])
def test_matrix_round_trip_including_pi(angle):
    axes = torch.randn(30, 3, generator=gen(6), dtype=F64)
    q = axis_angle(axes, torch.full((30,), angle, dtype=F64))
    q2 = matrix_to_quat(quat_to_matrix(q))
    assert bool((q2[..., 0] >= 0).all())
    assert torch.allclose(quat_align(q2, q), q, atol=1e-7)
    R = torch.from_numpy(scipy_rot(q).as_matrix())
    assert torch.allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)


# ------------------------------------------------------------------------------------------------
# log / exp (seed 000 eq. 5-6)
# ------------------------------------------------------------------------------------------------


def test_half_angle_convention():
    q = axis_angle([0.0, 0.0, 1.0], 1.2)
    eta = quat_log(q)
    assert torch.allclose(eta, torch.tensor([0.0, 0.0, 0.6], dtype=F64), atol=1e-15)  # theta / 2
    # arccos form of eq. 5 (no factor 2)
    u = q[1:]
    assert torch.allclose(eta, torch.arccos(q[0]) * u / u.norm(), atol=1e-15)
    assert torch.allclose(quat_to_rotvec(q), torch.from_numpy(scipy_rot(q).as_rotvec()), atol=1e-12)
    assert torch.allclose(rotvec_to_quat(quat_to_rotvec(q)), q, atol=1e-12)
    assert torch.allclose(quat_exp(eta), q, atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-4, 1e-3, 2.1e-3, 0.3, 1.5, 3.0, math.pi - 1e-6])
def test_log_exp_round_trip(angle):
    axes = torch.randn(40, 3, generator=gen(7), dtype=F64)
    q = axis_angle(axes, torch.full((40,), angle, dtype=F64))
    eta = quat_log(q)
    assert torch.allclose(eta.norm(dim=-1), torch.full((40,), angle / 2, dtype=F64), atol=1e-12)
    assert torch.allclose(quat_exp(eta), q, atol=1e-12)
    # shortest path: -q has the same log
    assert torch.allclose(quat_log(-q), eta, atol=1e-12)
    # exp -> log on the ball ||eta|| < pi/2
    assert torch.allclose(quat_log(quat_exp(eta)), eta, atol=1e-10)


def test_log_exp_float32():
    q = random_quat(100, generator=gen(8))
    assert q.dtype == torch.float32
    eta = quat_log(q)
    assert eta.dtype == torch.float32
    assert torch.allclose(quat_exp(eta), quat_canonical(q), atol=1e-5)


@pytest.mark.parametrize("form", ["world", "frame"])
def test_log_map_at_auxiliary_round_trip(form):
    q = random_quat(64, generator=gen(9), dtype=F64)
    qa = random_quat(64, generator=gen(10), dtype=F64)
    eta = log_map(q, qa, form=form)
    assert float(eta.norm(dim=-1).max()) <= math.pi / 2 + 1e-12
    assert torch.allclose(quat_align(exp_map(eta, qa, form=form), q), q, atol=1e-12)
    # sign of q or q_a does not matter (shortest-path choice before every log)
    assert torch.allclose(log_map(-q, qa, form=form), eta, atol=1e-12)
    assert torch.allclose(log_map(q, -qa, form=form), eta, atol=1e-12)
    # broadcasting one auxiliary quaternion over many
    e1 = log_map(q, qa[0], form=form)
    assert e1.shape == (64, 3)


def test_tangent_forms_world_vs_frame():
    """world eta lives on world axes, frame eta on q_a's axes: eta_world = R(q_a) eta_frame."""
    q = random_quat(32, generator=gen(11), dtype=F64)
    qa = random_quat(32, generator=gen(12), dtype=F64)
    ew = log_map(q, qa, form="world")
    ef = log_map(q, qa, form="frame")
    assert torch.allclose(ew, quat_rotate(qa, ef), atol=1e-12)
    # a rotated goal: the frame form is invariant, the world form is not
    r = random_quat(32, generator=gen(13), dtype=F64)  # fixed offsets relative to the goal
    g = random_quat(1, generator=gen(14), dtype=F64)[0]
    assert torch.allclose(
        log_map(quat_mul(qa, r), qa, form="frame"),
        log_map(quat_mul(g, quat_mul(qa, r)), quat_mul(g, qa), form="frame"),
        atol=1e-12,
    )
    assert not torch.allclose(
        log_map(quat_mul(qa, r), qa, form="world"),
        log_map(quat_mul(g, quat_mul(qa, r)), quat_mul(g, qa), form="world"),
        atol=1e-3,
    )
    # identity auxiliary: both forms coincide with quat_log
    assert torch.allclose(log_map(q, quat_identity(dtype=F64), form="world"), quat_log(q), atol=1e-14)
    assert torch.allclose(log_map(q, quat_identity(dtype=F64), form="frame"), quat_log(q), atol=1e-14)
    # paper eq. 7: q = exp(eta) * q_a
    assert torch.allclose(quat_align(quat_mul(quat_exp(ew), qa), q), q, atol=1e-12)


def test_quat_angle():
    p = axis_angle([1.0, 0, 0], 0.3)
    q = axis_angle([1.0, 0, 0], -0.5)
    assert abs(float(quat_angle(p, q)) - 0.8) < 1e-12
    assert abs(float(quat_angle(p, -q)) - 0.8) < 1e-12


# ------------------------------------------------------------------------------------------------
# gradients: finite at and near the identity, gradcheck in float64
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [0.0, 1e-6, 1e-3, 0.7, 2.5])
def test_gradcheck_log(angle):
    q = axis_angle([0.3, -0.5, 0.8], angle).clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: quat_log(x), (q,), eps=1e-7, atol=1e-6)


@pytest.mark.parametrize("scale", [0.0, 1e-6, 1e-3, 0.4, 1.2])
def test_gradcheck_exp(scale):
    eta = (scale * torch.tensor([0.3, -0.5, 0.8], dtype=F64)).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: quat_exp(x), (eta,), eps=1e-7, atol=1e-6)


def test_gradients_finite_at_identity():
    q = quat_identity(3, dtype=F64).requires_grad_(True)
    quat_log(q).sum().backward()
    assert torch.isfinite(q.grad).all()
    # d log / d u = I at the identity
    q = quat_identity(dtype=F64).requires_grad_(True)
    J = torch.autograd.functional.jacobian(lambda x: quat_log(x, validate=False), q)
    assert torch.allclose(J[:, 1:], torch.eye(3, dtype=F64), atol=1e-12)
    eta = torch.zeros(3, dtype=F64, requires_grad=True)
    quat_exp(eta).sum().backward()
    assert torch.isfinite(eta.grad).all()


@pytest.mark.parametrize("form", ["world", "frame"])
def test_gradcheck_log_exp_map_wrt_auxiliary(form):
    q = random_quat(4, generator=gen(15), dtype=F64)
    qa = quat_mul(q, axis_angle(torch.randn(4, 3, generator=gen(16), dtype=F64), torch.full((4,), 1e-5)))
    qa.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: log_map(q, a, form=form), (qa,), eps=1e-7, atol=1e-6)
    eta = (0.3 * torch.randn(4, 3, generator=gen(17), dtype=F64)).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda e, a: exp_map(e, a, form=form), (eta, qa), eps=1e-7, atol=1e-6)


def test_gradcheck_matrix_conversions_and_mean():
    q = random_quat(3, generator=gen(18), dtype=F64).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: quat_to_matrix(x), (q,))
    R = quat_to_matrix(random_quat(3, generator=gen(19), dtype=F64)).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda m: matrix_to_quat(m, validate=False), (R,))
    c = quat_mul(
        random_quat(1, generator=gen(20), dtype=F64),
        quat_exp(0.2 * torch.randn(6, 3, generator=gen(21), dtype=F64)),
    )
    c.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: quat_mean(x, validate=False), (c,))


# ------------------------------------------------------------------------------------------------
# chordal mean (seed 000 eq. 9) vs a brute-force maximiser of sum (q . p)^2
# ------------------------------------------------------------------------------------------------


def _objective(p: torch.Tensor, q: torch.Tensor, w: torch.Tensor | None = None) -> torch.Tensor:
    d2 = (p @ q.T) ** 2  # (S, N)
    return (d2 * (w if w is not None else 1.0)).sum(-1)


@pytest.mark.parametrize("seed,spread", [(0, 0.05), (1, 0.4), (2, 1.0), (3, 3.0)])
def test_chordal_mean_matches_brute_force(seed, spread):
    g = gen(100 + seed)
    center = random_quat(generator=g, dtype=F64)
    q = quat_mul(center, quat_exp(spread * torch.randn(25, 3, generator=g, dtype=F64)))
    q = q * torch.where(torch.rand(25, 1, generator=g) < 0.5, -1.0, 1.0).to(F64)  # random double-cover signs
    w = torch.rand(25, generator=g, dtype=F64)
    for weights in (None, w):
        m = quat_mean(q, weights)
        assert abs(float(m.norm()) - 1) < 1e-12 and float(m[0]) >= 0
        # brute force: global samples, then a fine local cloud around the best global sample
        cand = random_quat(100_000, generator=g, dtype=F64)
        best = cand[_objective(cand, q, weights).argmax()]
        for radius in (0.05, 0.005, 0.0005):
            local = quat_mul(best, quat_exp(radius * torch.randn(20_000, 3, generator=g, dtype=F64)))
            local = torch.cat((best[None], local))
            best = local[_objective(local, q, weights).argmax()]
        f_mean = float(_objective(m[None], q, weights)[0])
        f_best = float(_objective(best[None], q, weights)[0])
        assert f_mean >= f_best - 1e-9
        assert float(quat_angle(m, best)) < 5e-3


def test_chordal_mean_sign_invariance_batching_and_ref():
    g = gen(5)
    q = quat_mul(
        random_quat(3, 1, generator=g, dtype=F64),
        quat_exp(0.3 * torch.randn(3, 10, 3, generator=g, dtype=F64)),
    )
    m = quat_mean(q)
    assert m.shape == (3, 4)
    flips = torch.where(torch.rand(3, 10, 1, generator=g) < 0.5, -1.0, 1.0).to(F64)
    assert torch.allclose(quat_mean(q * flips), m, atol=1e-12)
    for b in range(3):
        assert torch.allclose(quat_mean(q[b]), m[b], atol=1e-12)
    assert torch.allclose(quat_mean(q, ref=-m), -m, atol=1e-12)
    # mean over another dim: (N, B, 4) with dim=0
    assert torch.allclose(quat_mean(q.transpose(0, 1), dim=0), m, atol=1e-12)
    # identical inputs: the mean is that quaternion (canonical sign)
    one = quat_canonical(random_quat(generator=g, dtype=F64))
    assert torch.allclose(quat_mean(one.expand(5, 4)), one, atol=1e-12)


def test_make_continuous_and_align():
    g = gen(6)
    traj = quat_exp(torch.linspace(0, 1.4, 50, dtype=F64)[:, None] * torch.tensor([0.2, 0.5, 0.9], dtype=F64))
    flips = torch.where(torch.rand(50, 1, generator=g) < 0.5, -1.0, 1.0).to(F64)
    c = quat_make_continuous(traj * flips)
    assert bool(((c[1:] * c[:-1]).sum(-1) > 0).all())
    assert torch.allclose(c * flips[:1], traj, atol=1e-15)
    batched = quat_make_continuous(torch.stack((traj * flips, -traj)), dim=1)
    assert bool(((batched[:, 1:] * batched[:, :-1]).sum(-1) > 0).all())
    a = quat_align(traj * flips, traj[0])
    assert bool(((a * traj[0]).sum(-1) >= 0).all())


# ------------------------------------------------------------------------------------------------
# property tests (bounded by the profile in tests/conftest.py)
# ------------------------------------------------------------------------------------------------

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quat4 = st.tuples(finite, finite, finite, finite).filter(lambda v: sum(c * c for c in v) > 1e-3)


@given(quat4)
def test_property_log_exp_matrix(v):
    q = quat_normalize(torch.tensor(v, dtype=F64))
    eta = quat_log(q)
    assert float(eta.norm()) <= math.pi / 2 + 1e-12
    assert torch.allclose(quat_exp(eta), quat_canonical(q), atol=1e-9) or abs(float(q[0])) < 1e-9
    assert torch.allclose(quat_align(matrix_to_quat(quat_to_matrix(q)), q), q, atol=1e-9)


@given(quat4, quat4, st.sampled_from(["world", "frame"]))
def test_property_log_map_round_trip(v1, v2, form):
    q = quat_normalize(torch.tensor(v1, dtype=F64))
    qa = quat_normalize(torch.tensor(v2, dtype=F64))
    eta = log_map(q, qa, form=form)
    back = exp_map(eta, qa, form=form)
    assert float(quat_angle(back, q)) < 1e-6


@given(st.lists(quat4, min_size=1, max_size=8), st.lists(st.booleans(), min_size=8, max_size=8))
def test_property_mean_sign_invariant(vs, flips):
    q = quat_normalize(torch.tensor(vs, dtype=F64))
    s = torch.tensor([-1.0 if f else 1.0 for f in flips[: len(vs)]], dtype=F64)[:, None]
    m1, m2 = quat_mean(q), quat_mean(q * s)
    # q q^T == (-q)(-q)^T exactly, so the flipped inputs give the very same matrix and mean
    assert torch.equal(m1, m2)
    assert abs(float(m1.norm()) - 1.0) < 1e-9


@given(quat4, quat4)
def test_property_product_norm_and_conj(v1, v2):
    p, q = torch.tensor(v1, dtype=F64), torch.tensor(v2, dtype=F64)
    assert torch.allclose(quat_mul(p, q).norm(), p.norm() * q.norm(), rtol=1e-12)
    assert torch.allclose(quat_conj(quat_mul(p, q)), quat_mul(quat_conj(q), quat_conj(p)), atol=1e-12)


# ------------------------------------------------------------------------------------------------
# bad input: errors name the problem and the expected shape
# ------------------------------------------------------------------------------------------------


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        quat_log(torch.zeros(5, 3))
    with pytest.raises(ValueError, match="NaN"):
        quat_log(torch.tensor([float("nan"), 0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="unit quaternions"):
        quat_log(torch.tensor([1.0, 1.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="unit quaternions"):
        log_map(random_quat(3), torch.tensor([2.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="form"):
        log_map(random_quat(3), random_quat(3), form="body")
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        quat_exp(torch.zeros(4))
    with pytest.raises(ValueError, match="rotation matrices"):
        matrix_to_quat(2 * torch.eye(3))
    with pytest.raises(ValueError, match="rotation matrices"):
        matrix_to_quat(torch.diag(torch.tensor([1.0, 1.0, -1.0])))  # reflection
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        matrix_to_quat(torch.eye(4))
    with pytest.raises(ValueError, match="cannot be normalised"):
        quat_normalize(torch.zeros(2, 4))
    with pytest.raises(ValueError, match="unit quaternions"):
        quat_mean(torch.ones(3, 4))
    with pytest.raises(ValueError, match="non-negative"):
        quat_mean(random_quat(3), torch.tensor([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="all be zero"):
        quat_mean(random_quat(3), torch.zeros(3))
    # normalisation is explicit, and then accepted
    q = quat_normalize(torch.tensor([2.0, 0.0, 0.0, 0.0]))
    assert torch.equal(quat_log(q), torch.zeros(3))
    # numpy input is converted
    assert quat_log(np.array([1.0, 0.0, 0.0, 0.0])).dtype == F64
