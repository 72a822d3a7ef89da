"""Seed 004's method: attractor encoding (eq. 1-2), full-pose TP-GMM with quaternion-matrix task
parameters (eq. 3-4) on the existing TPGMM, the tangent variant, the tracking input rows."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lfd_torch.geometry import (
    frames_from_poses,
    project_to_frames,
    quat_conj,
    quat_mul,
    quat_slerp,
    quat_to_matrix,
    random_quat,
)
from lfd_torch.mixtures import TPGMM
from lfd_torch.policies.attractor import (
    AttractorGains,
    ReachModel,
    TrackModel,
    TrunkAttractorConfig,
    encode_attractors,
    integrate_attractors,
)


def _demo(seed: int, n: int = 200, T: float = 4.0):
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, T, n, dtype=torch.float64)
    s = t / T
    s = s**3 * (10 - 15 * s + 6 * s**2)
    p0 = torch.tensor([0.3, 0.0, 0.5], dtype=torch.float64) + 0.02 * torch.randn(
        3, generator=g, dtype=torch.float64
    )
    p1 = torch.tensor([-0.1, 0.3, 0.45], dtype=torch.float64) + 0.02 * torch.randn(
        3, generator=g, dtype=torch.float64
    )
    p = (
        p0
        + (p1 - p0) * s[:, None]
        + 0.05 * torch.sin(math.pi * s)[:, None] * torch.tensor([0, 0, 1.0], dtype=torch.float64)
    )
    q0 = torch.tensor([0.9, 0.1, 0.4, 0.0], dtype=torch.float64)
    q1 = torch.tensor([0.8, -0.5, -0.3, 0.1], dtype=torch.float64)
    q0, q1 = q0 / q0.norm(), q1 / q1.norm()
    q = quat_slerp(q0, q1, s)
    return t, p, q, (p0, q0), (p1, q1)


def test_paper_gains_damping_ratios_and_critical_setting():
    g = AttractorGains()
    assert g.position_damping_ratio == pytest.approx(50 / (2 * math.sqrt(500)))  # 1.118
    assert g.orientation_damping_ratio == pytest.approx(25 / (2 * math.sqrt(250)))  # 0.791
    c = AttractorGains.critically_damped()
    assert c.position_damping_ratio == pytest.approx(1.0) and c.orientation_damping_ratio == pytest.approx(
        1.0
    )
    with pytest.raises(ValueError, match="kp"):
        AttractorGains(kp=0)


@pytest.mark.parametrize("gains", [AttractorGains(), AttractorGains.critically_damped()])
def test_encoding_then_integrating_eq_1_2_reproduces_the_demonstration(gains):
    t, p, q, *_ = _demo(0)
    ph, qh = encode_attractors(t, p, q, gains)
    assert (ph - p).abs().max() > 1e-3  # the attractor leads the motion
    dt = float(t[1] - t[0])
    v0 = (p[1] - p[0]) / dt
    pr, qr, _, _ = integrate_attractors(
        ph[1:], qh[1:], dt, p[0], q[0], v0=v0, gains=gains, substeps=20, p_hat0=ph[0], q_hat0=qh[0]
    )
    assert (pr - p[1:]).norm(dim=-1).max() < 1e-3
    ang = 2 * torch.atan2(
        quat_mul(qr, quat_conj(q[1:]))[:, 1:].norm(dim=-1), quat_mul(qr, quat_conj(q[1:]))[:, 0].abs()
    )
    assert float(ang.max()) < math.radians(1.0)


def test_quaternion_matrix_frames_project_to_frame_relative_orientation():
    """A = blockdiag(1, R, Q): the quaternion block of A^-1 (xi - b) is conj(q_j) * q (seed 004 eq. 4)."""
    g = torch.Generator().manual_seed(3)
    qj = random_quat(2, generator=g, dtype=torch.float64)
    oj = torch.randn(2, 3, generator=g, dtype=torch.float64)
    f = frames_from_poses(oj, qj, input="time", with_quaternion=True)
    assert f.A.shape == (2, 8, 8)
    xi = torch.cat(
        [
            torch.tensor([[0.5]], dtype=torch.float64),
            torch.randn(1, 3, generator=g, dtype=torch.float64),
            random_quat(1, generator=g, dtype=torch.float64),
        ],
        -1,
    )
    X = project_to_frames(xi, f.A, f.b)  # (2, 1, 8)
    for j in range(2):
        assert torch.allclose(X[j, 0, 4:], quat_mul(quat_conj(qj[j]), xi[0, 4:]), atol=1e-12)
        assert X[j, 0, 0] == xi[0, 0]


def test_existing_tpgmm_serves_the_full_pose_model_eq_3():
    """TPGMM.predict with the D = 8 quaternion-matrix frames equals eq. 3's product of the linearly
    transformed Gaussians followed by GMR, computed here independently in numpy."""
    demos = [_demo(s) for s in range(4)]
    model = ReachModel(n_components=3, n_points=60).fit(
        [d[0] for d in demos],
        [d[1] for d in demos],
        [d[2] for d in demos],
        torch.stack([torch.stack([d[3][0], d[4][0]]) for d in demos]),
        torch.stack([torch.stack([d[3][1], d[4][1]]) for d in demos]),
    )
    tp = model.tpgmm
    assert isinstance(tp, TPGMM) and tp.means.shape == (2, 3, 8)
    fp = torch.stack([demos[0][3][0], demos[0][4][0]])
    fq = torch.stack([demos[0][3][1], demos[0][4][1]])
    A = frames_from_poses(fp, fq, input="time", with_quaternion=True).A.numpy()
    b = frames_from_poses(fp, fq, input="time", with_quaternion=True).b.numpy()
    t, ph, qh = model.predict(fp, fq, n=20)
    mu, S, w = tp.means.numpy(), tp.covariances.numpy(), tp.weights.numpy()
    for n in range(0, 20, 7):
        tn = float(t[n])
        m_k, S_k = [], []
        for k in range(3):
            P = sum(np.linalg.inv(A[j] @ S[j, k] @ A[j].T) for j in range(2))
            Sk = np.linalg.inv(P)
            mk = Sk @ sum(np.linalg.inv(A[j] @ S[j, k] @ A[j].T) @ (A[j] @ mu[j, k] + b[j]) for j in range(2))
            m_k.append(mk)
            S_k.append(Sk)
        h = np.array(
            [
                w[k] * np.exp(-0.5 * (tn - m_k[k][0]) ** 2 / S_k[k][0, 0]) / np.sqrt(S_k[k][0, 0])
                for k in range(3)
            ]
        )
        h /= h.sum()
        y = sum(h[k] * (m_k[k][1:] + S_k[k][1:, 0] / S_k[k][0, 0] * (tn - m_k[k][0])) for k in range(3))
        assert np.allclose(ph[n].numpy(), y[:3], atol=1e-8)
        qy = y[3:] / np.linalg.norm(y[3:])
        assert abs(abs(float(np.dot(qh[n].numpy(), qy))) - 1) < 1e-8


def test_frame_quaternion_sign_does_not_change_the_reproduction():
    """Double cover: a new frame given as -q reproduces the same poses (hemisphere handling)."""
    demos = [_demo(s) for s in range(4)]
    model = ReachModel(n_components=3, n_points=60).fit(
        [d[0] for d in demos],
        [d[1] for d in demos],
        [d[2] for d in demos],
        torch.stack([torch.stack([d[3][0], d[4][0]]) for d in demos]),
        torch.stack([torch.stack([d[3][1], d[4][1]]) for d in demos]),
    )
    fp = torch.stack([demos[1][3][0], demos[1][4][0]])
    fq = torch.stack([demos[1][3][1], demos[1][4][1]])
    _, p1, q1 = model.predict(fp, fq)
    _, p2, q2 = model.predict(fp, fq * torch.tensor([[1.0], [-1.0]], dtype=torch.float64))
    assert torch.allclose(p1, p2, atol=1e-9)
    assert torch.allclose((q1 * q2).sum(-1).abs(), torch.ones(len(q1), dtype=torch.float64), atol=1e-9)
    # and it reproduces the demonstration it came from
    assert (p1[-1] - demos[1][1][-1]).norm() < 0.03


@pytest.mark.parametrize("orientation", ["quaternion", "tangent"])
def test_both_orientation_forms_generalise_to_new_frames(orientation):
    demos = [_demo(s) for s in range(6)]
    model = ReachModel(n_components=3, n_points=60, orientation=orientation).fit(
        [d[0] for d in demos],
        [d[1] for d in demos],
        [d[2] for d in demos],
        torch.stack([torch.stack([d[3][0], d[4][0]]) for d in demos]),
        torch.stack([torch.stack([d[3][1], d[4][1]]) for d in demos]),
    )
    new = _demo(11)
    fp = torch.stack([new[3][0], new[4][0]])
    fq = torch.stack([new[3][1], new[4][1]])
    _, ph, qh = model.predict(fp, fq)
    assert torch.allclose(qh.norm(dim=-1), torch.ones(len(qh), dtype=torch.float64))
    assert (ph[-1] - new[4][0]).norm() < 0.03 and (ph[0] - new[3][0]).norm() < 0.03  # K = 3, 6 demos
    assert float((qh[-1] * new[4][1]).sum().abs()) > math.cos(math.radians(5) / 2)


def _track_demo(seed: int, n: int = 150):
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 6, n, dtype=torch.float64)
    ph = torch.rand(3, 3, generator=g, dtype=torch.float64) * 6
    cup = torch.stack(
        [
            0.2 + 0.1 * torch.sin(0.5 * t + ph[0, 0]),
            0.1 * torch.sin(0.7 * t + ph[1, 0]),
            0.5 + 0.05 * torch.sin(0.3 * t + ph[2, 0]),
        ],
        -1,
    )
    ang = 0.3 * torch.sin(0.4 * t + ph[0, 1])
    cq = torch.stack(
        [torch.cos(ang / 2), torch.zeros_like(ang), torch.sin(ang / 2), torch.zeros_like(ang)], -1
    )
    offset = torch.tensor([0.0, 0.0, -0.05], dtype=torch.float64)
    from lfd_torch.geometry import quat_rotate

    p = cup + quat_rotate(cq, offset.expand(n, 3))
    return t, p, cq.clone(), cup, cq


def test_tracking_input_rows_carry_information_only_in_the_world_form():
    demos = [_track_demo(s) for s in range(4)]
    args = (
        [d[0] for d in demos],
        [d[1] for d in demos],
        [d[2] for d in demos],
        [d[3] for d in demos],
        [d[4] for d in demos],
    )
    lit = TrackModel(n_components=3, input_frame="object").fit(*args)
    ours = TrackModel(n_components=3, input_frame="world").fit(*args)
    x_lit = lit.X_frames[0, 0, :, :3]
    x_ours = ours.X_frames[0, 0, :, :3]
    assert float(x_lit.abs().max()) < 1e-12  # the cup seen from itself: identically zero
    assert float(x_ours.var(0).min()) > 1e-4  # the cup position in base coordinates varies
    new = _track_demo(9)
    p_hat, q_hat = ours.predict(new[3], new[4])
    assert (p_hat - new[1]).norm(dim=-1).mean() < 0.02
    # the literal form's cup-frame Gaussians have a degenerate input block (floored variance only),
    # so its cup-frame regression cannot depend on where the cup is
    assert (
        float(lit.tpgmm.covariances[0, :, :3, :3].diagonal(dim1=-2, dim2=-1).max())
        < 1e-6 * float(ours.tpgmm.covariances[0, :, :3, :3].diagonal(dim1=-2, dim2=-1).max())
        or float(lit.tpgmm.means[0, :, :3].abs().max()) < 1e-9
    )


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="orientation"):
        TrunkAttractorConfig(orientation="euler")
    with pytest.raises(ValueError, match="task"):
        TrunkAttractorConfig(task="fly")
    with pytest.raises(ValueError, match="n_components"):
        TrunkAttractorConfig(n_components=0)


def _two_frame_tangent_model(fusion: str) -> ReachModel:
    """K = 2, two frames at x = 0 and x = 1 (identity orientations). Component 0 (t = 1) agrees in the
    world (x = 0.2 from both frames). Component 1 (t = 3, the end) disagrees: the start frame puts it at
    x = 0.5, loosely and anti-correlated with t, the goal frame at x = 1.0, tightly."""
    z = [0.0] * 5
    mu = torch.tensor(
        [[[1.0, 0.2, *z], [3.0, 0.5, *z]], [[1.0, -0.8, *z], [3.0, 0.0, *z]]], dtype=torch.float64
    )
    c = torch.eye(7, dtype=torch.float64).repeat(2, 2, 1, 1) * 0.01
    c[:, :, 0, 0] = 0.25  # t std 0.5
    c[:, 0, 1, 1] = 1e-4
    c[0, 1, 1, 1] = 0.04
    c[0, 1, 0, 1] = c[0, 1, 1, 0] = -0.95 * 0.5 * 0.2  # corr(t, x) = -0.95 in the start frame
    c[1, 1, 1, 1] = 1e-4
    tp = TPGMM.from_params(torch.full((2,), 0.5, dtype=torch.float64), mu, c)
    return ReachModel(n_components=2, orientation="tangent", fusion=fusion, tpgmm=tp, duration=3.0)


_FP = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
_FQ = torch.tensor([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)


def test_tangent_output_fusion_multiplies_the_per_frame_gmr_outputs():
    model = _two_frame_tangent_model("outputs")
    t, ph, _ = model.predict(_FP, _FQ, n=5)
    # by hand, per frame: GMR over the two components (1-d input t), then the product over frames
    m, c, w = model.tpgmm.means, model.tpgmm.covariances, model.tpgmm.weights
    xs, vs = [], []
    for j in range(2):
        lik = torch.stack(
            [
                w[k] * torch.exp(-0.5 * (t - m[j, k, 0]) ** 2 / c[j, k, 0, 0]) / c[j, k, 0, 0].sqrt()
                for k in range(2)
            ]
        )
        h = lik / lik.sum(0)
        mk = torch.stack(
            [_FP[j, 0] + m[j, k, 1] + c[j, k, 1, 0] / c[j, k, 0, 0] * (t - m[j, k, 0]) for k in range(2)]
        )
        vk = torch.stack([c[j, k, 1, 1] - c[j, k, 1, 0] ** 2 / c[j, k, 0, 0] for k in range(2)])
        x = (h * mk).sum(0)
        xs.append(x)
        vs.append((h * (vk[:, None] + mk**2)).sum(0) - x**2)
    x, v = torch.stack(xs), torch.stack(vs)
    expected = (x / v).sum(0) / (1 / v).sum(0)
    assert torch.allclose(ph[:, 0], expected, atol=1e-6)
    assert abs(float(ph[-1, 0]) - 1.0) < 0.05  # the tight goal frame holds the end (0.963)


def test_component_fusion_moves_the_time_mean_when_frames_disagree():
    """Eq. 3's joint product pulls the end component's time mean towards component 0 (the start frame's
    t-x correlation), so GMR at t = T weights component 0's regression: the failure measured on the
    trunk (module docstring, "Fusion order")."""
    model = _two_frame_tangent_model("components")
    fm, _, _ = model._fuse_tangent(_FP, _FQ)
    assert float(fm[1, 0]) < 2.0  # 1.92; was 3.0 in both frames
    _, ph_c, _ = model.predict(_FP, _FQ, n=5)
    _, ph_o, _ = _two_frame_tangent_model("outputs").predict(_FP, _FQ, n=5)
    assert abs(float(ph_c[-1, 0]) - 1.0) > 0.1 > abs(float(ph_o[-1, 0]) - 1.0)


def test_reach_model_rejects_an_unknown_fusion():
    with pytest.raises(ValueError, match="fusion"):
        ReachModel(fusion="product")


@pytest.mark.parametrize("orientation", ["tangent", "quaternion"])
def test_plotted_components_are_what_the_fusion_order_combines(orientation):
    """Fig. 2's green ellipsoids: eq. 3's product for ``fusion="components"``; for ``"outputs"`` (no
    product of components is formed) each frame's components moved into the world, A_j mu_jk + b_j."""
    demos = [_demo(s) for s in range(4)]
    fitted = ReachModel(n_components=3, n_points=60, orientation=orientation, fusion="outputs").fit(
        [d[0] for d in demos],
        [d[1] for d in demos],
        [d[2] for d in demos],
        torch.stack([torch.stack([d[3][0], d[4][0]]) for d in demos]),
        torch.stack([torch.stack([d[3][1], d[4][1]]) for d in demos]),
    )
    new = _demo(11)
    fp = torch.stack([new[3][0], new[4][0]])
    fq = torch.stack([new[3][1], new[4][1]])
    m, c, label = fitted.plotted_components(fp, fq)
    assert m.shape == (2 * 3, 3) and c.shape == (2 * 3, 3, 3) and "per frame" in label
    # frame 1 (the goal) holds its last-in-time component's position at the goal frame's image
    mu_local = fitted.tpgmm.means[1, :, 1:4]  # (K, 3) in the goal frame
    k_end = int(fitted.tpgmm.means[1, :, 0].argmax())
    R = quat_to_matrix(fq[1])
    assert torch.allclose(m[3 + k_end], R @ mu_local[k_end] + fp[1], atol=1e-9)
    fitted.fusion = "components"
    m_c, c_c, label_c = fitted.plotted_components(fp, fq)
    fm, fc = fitted.fused_components(fp, fq)
    assert "eq. 3" in label_c and torch.equal(m_c, fm) and torch.equal(c_c, fc)
    assert m_c.shape == (3, 3)
