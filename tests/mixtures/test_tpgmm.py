"""TP-GMM EM and TP-GMR (both fusion orders, with and without frame weights) against a per-step
reference written from the equations, gradients w.r.t. the frames, model selection, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lfd_torch import TPGMM
from lfd_torch.mixtures import frame_weights_from_demos, select_gmm, select_tpgmm


def rot2(theta: float) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def frame(theta: float, p: tuple[float, float]) -> tuple[torch.Tensor, torch.Tensor]:
    """Time + 2-D position frame: A = blockdiag(1, R), b = [0, p]."""
    a = torch.eye(3, dtype=torch.float64)
    a[1:, 1:] = rot2(theta)
    return a, torch.tensor([0.0, *p], dtype=torch.float64)


@pytest.fixture(scope="module")
def tp_setup() -> dict:
    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 60, dtype=torch.float64)
    data, frames_a, frames_b = [], [], []
    for d in range(5):
        a1, b1 = frame(0.3 * d, (0.1 * d, -0.05 * d))
        a2, b2 = frame(-0.2 * d + 0.5, (1.0 + 0.05 * d, 0.5))
        # first half shaped in frame 1 (leaves its origin along its x axis), second half shaped in
        # frame 2 (arrives at its origin along its x axis), blended smoothly in between
        local1 = torch.stack([0.6 * t, 0.1 * torch.sin(math.pi * t)], -1)
        local2 = torch.stack([0.6 * (t - 1), 0.05 * torch.sin(2 * math.pi * t)], -1)
        s_blend = torch.sigmoid((t - 0.5) * 12).unsqueeze(-1)
        pos = (1 - s_blend) * (local1 @ a1[1:, 1:].T + b1[1:]) + s_blend * (local2 @ a2[1:, 1:].T + b2[1:])
        pos = pos + 0.003 * torch.randn(60, 2, generator=g, dtype=torch.float64)
        xi = torch.cat([t.unsqueeze(-1), pos], -1)
        a = torch.stack([a1, a2])
        b = torch.stack([b1, b2])
        local = torch.linalg.solve(a.unsqueeze(1), (xi.unsqueeze(0) - b.unsqueeze(1)).unsqueeze(-1)).squeeze(
            -1
        )
        data.append(local)
        frames_a.append(a)
        frames_b.append(b)
    x_frames = torch.cat(data, dim=1)  # (J, N, D)
    tp = TPGMM(4, seed=0).fit(x_frames)
    return {"tp": tp, "X": x_frames, "A": frames_a, "b": frames_b, "t": t, "per_demo": torch.stack(data, 1)}


def reference_tpgmr(tp: TPGMM, t: torch.Tensor, a: torch.Tensor, b: torch.Tensor, alpha, fusion: str):
    """Per-step numpy loop from the equations (what a numpy user writes today)."""
    w, mu, sig = tp.weights.numpy(), tp.means.numpy(), tp.covariances.numpy()
    a, b = a.numpy(), b.numpy()
    j_frames, k_comp = mu.shape[:2]
    means, covs = [], []

    def gauss(x, m, s):
        return math.exp(-0.5 * (x - m) ** 2 / s) / math.sqrt(2 * math.pi * s)

    for n, tn in enumerate(t.numpy()):
        al = np.ones(j_frames) if alpha is None else alpha[:, n]
        if fusion == "components":
            fm, fc = [], []
            for k in range(k_comp):
                lam = sum(al[j] * np.linalg.inv(a[j] @ sig[j, k] @ a[j].T) for j in range(j_frames))
                c = np.linalg.inv(lam)
                m = c @ sum(
                    al[j] * np.linalg.inv(a[j] @ sig[j, k] @ a[j].T) @ (a[j] @ mu[j, k] + b[j])
                    for j in range(j_frames)
                )
                fm.append(m)
                fc.append(c)
            h = np.array([w[k] * gauss(tn, fm[k][0], fc[k][0, 0]) for k in range(k_comp)])
            h /= h.sum()
            cm = [
                fm[k][1:] + fc[k][1:, :1] @ np.array([(tn - fm[k][0]) / fc[k][0, 0]]) for k in range(k_comp)
            ]
            cc = [fc[k][1:, 1:] - np.outer(fc[k][1:, 0], fc[k][0, 1:]) / fc[k][0, 0] for k in range(k_comp)]
            mean = sum(h[k] * cm[k] for k in range(k_comp))
            cov = sum(h[k] * (cc[k] + np.outer(cm[k] - mean, cm[k] - mean)) for k in range(k_comp))
        else:
            lam_sum, info = 0.0, 0.0
            for j in range(j_frames):
                h = np.array([w[k] * gauss(tn, mu[j, k, 0], sig[j, k, 0, 0]) for k in range(k_comp)])
                h /= h.sum()
                cm = [
                    mu[j, k, 1:] + sig[j, k, 1:, 0] * (tn - mu[j, k, 0]) / sig[j, k, 0, 0]
                    for k in range(k_comp)
                ]
                cc = [
                    sig[j, k, 1:, 1:] - np.outer(sig[j, k, 1:, 0], sig[j, k, 0, 1:]) / sig[j, k, 0, 0]
                    for k in range(k_comp)
                ]
                mj = sum(h[k] * cm[k] for k in range(k_comp))
                cj = sum(h[k] * (cc[k] + np.outer(cm[k] - mj, cm[k] - mj)) for k in range(k_comp))
                r = a[j][1:, 1:]
                cw = r @ cj @ r.T / al[j]
                lam = np.linalg.inv(cw)
                lam_sum = lam_sum + lam
                info = info + lam @ (r @ mj + b[j][1:])
            cov = np.linalg.inv(lam_sum)
            mean = cov @ info
        means.append(mean)
        covs.append(cov)
    return np.array(means), np.array(covs)


@pytest.mark.parametrize("fusion", ["components", "outputs"])
@pytest.mark.parametrize("weighted", [False, True])
def test_tpgmr_matches_per_step_reference(tp_setup: dict, fusion: str, weighted: bool) -> None:
    tp, t = tp_setup["tp"], tp_setup["t"]
    a, b = frame(0.7, (0.2, 0.1))
    a2, b2 = frame(-0.4, (1.3, 0.6))
    A, B = torch.stack([a, a2]), torch.stack([b, b2])
    alpha = None
    if weighted:
        alpha = torch.stack([1 - 0.8 * t, 0.2 + 0.8 * t])
    mean, cov = tp.predict(t, A, B, [0], [1, 2], frame_weights=alpha, fusion=fusion)
    ref_m, ref_c = reference_tpgmr(tp, t, A, B, None if alpha is None else alpha.numpy(), fusion)
    np.testing.assert_allclose(mean.numpy(), ref_m, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cov.numpy(), ref_c, rtol=1e-7, atol=1e-12)


def test_all_ones_weights_equal_plain(tp_setup: dict) -> None:
    tp, t = tp_setup["tp"], tp_setup["t"]
    A, B = tp_setup["A"][0], tp_setup["b"][0]
    for fusion in ("components", "outputs"):
        m0, c0 = tp.predict(t, A, B, [0], [1, 2], fusion=fusion)
        m1, c1 = tp.predict(t, A, B, [0], [1, 2], fusion=fusion, frame_weights=torch.ones(2, t.shape[0]))
        torch.testing.assert_close(m0, m1)
        torch.testing.assert_close(c0, c1)


def test_retrieval_reproduces_demonstration(tp_setup: dict) -> None:
    tp, t = tp_setup["tp"], tp_setup["t"]
    for d in range(5):
        A, B = tp_setup["A"][d], tp_setup["b"][d]
        world = (A[0] @ tp_setup["per_demo"][0, d].unsqueeze(-1)).squeeze(-1) + B[0]
        mean, _ = tp.predict(t, A, B, [0], [1, 2])
        err = (mean - world[:, 1:]).norm(dim=-1)
        assert float(err.mean()) < 0.05
        assert float(err[0]) < 0.04 and float(err[-1]) < 0.04  # starts at frame 1, ends at frame 2 (1 m span)


def test_per_step_frames(tp_setup: dict) -> None:
    tp, t = tp_setup["tp"], tp_setup["t"]
    A, B = tp_setup["A"][1], tp_setup["b"][1]
    a_steps = A.unsqueeze(1).expand(2, t.shape[0], 3, 3)
    b_steps = B.unsqueeze(1).expand(2, t.shape[0], 3)
    m0, _ = tp.predict(t, A, B, [0], [1, 2])
    m1, _ = tp.predict(t, a_steps, b_steps, [0], [1, 2])
    torch.testing.assert_close(m0, m1)


def test_tpgmr_gradcheck_wrt_frames(tp_setup: dict) -> None:
    tp = tp_setup["tp"]
    t = torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64)
    a0, b0 = frame(0.3, (0.1, 0.2))
    a1, b1 = frame(-0.2, (1.0, 0.4))
    A = torch.stack([a0, a1]).requires_grad_(True)
    B = torch.stack([b0, b1]).requires_grad_(True)
    for fusion in ("components", "outputs"):

        def f(A, B, fusion=fusion):
            return tp.predict(t, A, B, [0], [1, 2], fusion=fusion)

        if fusion == "outputs":
            # perturbations must keep the block structure; check w.r.t. b and the rotation block only
            def f(R, B):  # noqa: F811
                A2 = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1)
                A2 = torch.cat([A2[:, :1], torch.cat([A2[:, 1:, :1], R], -1)], 1)
                return tp.predict(t, A2, B, [0], [1, 2], fusion="outputs")

            assert torch.autograd.gradcheck(f, (A[:, 1:, 1:].detach().clone().requires_grad_(True), B))
        else:
            assert torch.autograd.gradcheck(f, (A, B))


def test_frame_errors(tp_setup: dict) -> None:
    tp, t = tp_setup["tp"], tp_setup["t"]
    A, B = tp_setup["A"][0], tp_setup["b"][0]
    with pytest.raises(ValueError, match="J=2 frames"):
        tp.predict(t, A[:1], B[:1], [0], [1, 2])
    with pytest.raises(ValueError, match="D=3"):
        tp.predict(t, torch.eye(4).expand(2, 4, 4), torch.zeros(2, 4), [0], [1, 2])
    with pytest.raises(ValueError, match="queries"):
        tp.predict(t, A.unsqueeze(1).expand(2, 5, 3, 3), B, [0], [1, 2])
    mixing = A.clone()
    mixing[0, 1, 0] = 0.5
    with pytest.raises(ValueError, match="do not mix inputs and outputs"):
        tp.predict(t, mixing, B, [0], [1, 2], fusion="outputs")
    with pytest.raises(ValueError, match="frame_weights"):
        tp.predict(t, A, B, [0], [1, 2], frame_weights=torch.ones(3, 60))
    with pytest.raises(ValueError, match="positive"):
        tp.predict(t, A, B, [0], [1, 2], frame_weights=torch.zeros(2, 60))
    with pytest.raises(ValueError, match="fusion"):
        tp.predict(t, A, B, [0], [1, 2], fusion="both")
    with pytest.raises(ValueError, match=r"\(J=2, N, D=3\)"):
        tp.log_prob(torch.zeros(3, 10, 3))


def test_tpgmm_joint_likelihood_and_bic(tp_setup: dict) -> None:
    tp, x = tp_setup["tp"], tp_setup["X"]
    per_frame = sum(tp.frame_gmm(j).responsibilities(x[j]).shape[0] for j in range(2))
    assert per_frame == 2 * x.shape[1]
    n = x.shape[1]
    k, j, d = 4, 2, 3
    assert tp.n_parameters() == k - 1 + k * j * (d + d * (d + 1) // 2)
    torch.testing.assert_close(tp.bic(x), -2 * n * tp.score(x) + tp.n_parameters() * math.log(n))


def test_tpgmm_save_load(tmp_path, tp_setup: dict) -> None:
    tp = tp_setup["tp"]
    tp.save(tmp_path / "tp.pt")
    back = TPGMM.load(tmp_path / "tp.pt")
    torch.testing.assert_close(back.means, tp.means, rtol=0, atol=0)


def test_bic_selects_true_number_of_clusters() -> None:
    g = torch.Generator().manual_seed(0)
    centres = torch.tensor([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]], dtype=torch.float64)
    x = torch.cat([c + 0.3 * torch.randn(150, 2, generator=g, dtype=torch.float64) for c in centres])
    res = select_gmm(x, ks=range(1, 9), n_init=3)
    assert res.best_k == 4
    assert res.bic.shape == (8,) and res.model.n_components == 4
    one_frame = select_tpgmm(x.unsqueeze(0), ks=range(1, 9), n_init=3)
    assert one_frame.best_k == 4
    torch.testing.assert_close(one_frame.bic, res.bic)
    xf = torch.stack([x, x - torch.tensor([1.0, 2.0], dtype=torch.float64)])
    two = select_tpgmm(xf, ks=range(1, 7), n_init=2)
    assert two.best_k == int(torch.tensor(two.ks)[two.bic.argmin()])
    torch.testing.assert_close(two.model.bic(xf), two.bic[two.ks.index(two.best_k)])


def test_sweep_member_matches_single_fit(demo_points: torch.Tensor) -> None:
    res = select_gmm(demo_points, ks=[3, 5], n_init=1, seed=0, tol=1e-6, max_iter=300)
    from lfd_torch import GMM

    single = GMM(5, seed=0, tol=1e-6, max_iter=300).fit(demo_points)
    # same model class and data; k-means++ draws differ between batch layouts, so compare quality
    assert abs(float(res.log_likelihood[1]) - float(single.score(demo_points))) < 0.05


def test_frame_weights_eq4(tp_setup: dict) -> None:
    per_demo = tp_setup["per_demo"]  # (J, B, T, D)
    fw = frame_weights_from_demos(per_demo, dims=[1, 2])
    assert fw.weights.shape == (2, 60)
    torch.testing.assert_close(fw.weights.sum(0), torch.ones(60, dtype=torch.float64))
    # demos start at frame 1's origin and end at frame 2's: frame 1 dominates early, frame 2 late
    assert float(fw.weights[0, 0]) > 0.9 and float(fw.weights[1, -1]) > 0.9
    # reference for one step: Frobenius norms of the regularised precisions
    x = per_demo[..., 1:]
    n = 30
    var_all = x.reshape(2, -1, 2).var(1, correction=0)
    ref = []
    for j in range(2):
        c = torch.cov(x[j, :, n].T) + torch.diag(1e-3 * var_all[j] + 1e-12 * var_all.max())
        ref.append(torch.linalg.matrix_norm(torch.linalg.inv(c)))
    ref = torch.stack(ref)
    torch.testing.assert_close(fw.weights[:, n], ref / ref.sum())
    q = fw.at(torch.tensor([0.0, 0.5 / 59 + 30 / 59, 2.0]))
    torch.testing.assert_close(q[:, 0], fw.weights[:, 0])
    torch.testing.assert_close(q[:, 1], 0.5 * (fw.weights[:, 30] + fw.weights[:, 31]))
    torch.testing.assert_close(q[:, 2], fw.weights[:, -1])
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        frame_weights_from_demos(per_demo[:, :1])
