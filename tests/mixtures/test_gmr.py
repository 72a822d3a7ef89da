"""GMR: parity with the gmr package, covariance forms, gradients, batching."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gmr import GMM as PeerGMM

from lfd_torch import GMM


@pytest.fixture(scope="module")
def fitted(demo_points: torch.Tensor) -> GMM:
    return GMM(6, seed=0).fit(demo_points)


@pytest.mark.parametrize(("in_dims", "out_dims"), [([0], [1, 2, 3]), ([0, 2], [1, 3]), ([3], [0])])
def test_gmr_matches_gmr_package(fitted: GMM, in_dims: list[int], out_dims: list[int]) -> None:
    peer = PeerGMM(
        6, priors=fitted.weights.numpy(), means=fitted.means.numpy(), covariances=fitted.covariances.numpy()
    )
    g = np.random.default_rng(0)
    xq = g.uniform(0, 1, (25, len(in_dims)))
    mean, cov = fitted.predict(torch.from_numpy(xq), in_dims, out_dims)
    # gmr returns all the other dimensions in increasing order; pick ours among them
    rest = [d for d in range(4) if d not in in_dims]
    cols = [rest.index(d) for d in out_dims]
    peer_mean = peer.predict(np.array(in_dims), xq)[:, cols]
    np.testing.assert_allclose(mean.numpy(), peer_mean, rtol=1e-9, atol=1e-11)
    for m in range(0, 25, 6):
        mvn = peer.condition(np.array(in_dims), xq[m]).to_mvn()
        np.testing.assert_allclose(mean[m].numpy(), mvn.mean[cols], rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(cov[m].numpy(), mvn.covariance[np.ix_(cols, cols)], rtol=1e-7, atol=1e-12)


def test_sum_h2_covariance_form(fitted: GMM) -> None:
    t = torch.linspace(0, 1, 7, dtype=torch.float64)
    _, cov, h = fitted.predict(t, [0], [1, 2], covariance="sum_h2", return_responsibilities=True)
    c = fitted.covariances
    for i in range(t.shape[0]):  # eq. 5 written out per component
        ref = torch.zeros(2, 2, dtype=torch.float64)
        for k in range(6):
            s_oo = c[k][1:3, 1:3]
            s_oi = c[k][1:3, :1]
            ref += h[i, k] ** 2 * (s_oo - s_oi @ s_oi.T / c[k][0, 0])
        torch.testing.assert_close(cov[i], ref)
    with pytest.raises(ValueError, match="covariance must be"):
        fitted.predict(t, [0], [1], covariance="nope")


def test_gmr_gradcheck_inputs_and_params() -> None:
    w = torch.tensor([0.3, 0.7], dtype=torch.float64, requires_grad=True)
    m = torch.tensor([[0.2, 0.0, 1.0], [0.8, 1.0, -1.0]], dtype=torch.float64, requires_grad=True)
    base = torch.tensor([[[0.1, 0.02, 0.0], [0.02, 0.3, 0.05], [0.0, 0.05, 0.2]]] * 2, dtype=torch.float64)
    c = base.clone().requires_grad_(True)
    x = torch.tensor([[0.1], [0.5], [0.9]], dtype=torch.float64, requires_grad=True)

    def f(x, w, m, c):
        ww = w / w.sum()
        cs = 0.5 * (c + c.transpose(-1, -2))
        mean, cov = GMM.from_params(ww.detach() + (ww - ww.detach()), m, cs).predict(x, [0], [1, 2])
        return mean, cov

    assert torch.autograd.gradcheck(f, (x, w, m, c))


def test_batched_gmr_matches_members(demos: torch.Tensor) -> None:
    xb = torch.stack([demos[:3].reshape(-1, 4), demos[3:6].reshape(-1, 4)])
    gb = GMM(4, seed=0).fit(xb)
    t = torch.linspace(0, 1, 11, dtype=torch.float64).unsqueeze(-1)
    mean, cov = gb.predict(t, [0], [1, 2, 3])
    assert mean.shape == (2, 11, 3) and cov.shape == (2, 11, 3, 3)
    for i in range(2):
        mi, ci = gb[i].predict(t, [0], [1, 2, 3])
        torch.testing.assert_close(mean[i], mi)
        torch.testing.assert_close(cov[i], ci)


def test_exact_covariance_is_positive_definite(fitted: GMM) -> None:
    _, cov = fitted.predict(torch.linspace(-0.2, 1.2, 50, dtype=torch.float64), [0], [1, 2, 3])
    assert bool((torch.linalg.eigvalsh(cov) > 0).all())
