"""Correction components (seed 001 eq. 6-8) on GMM and TP-GMM."""

from __future__ import annotations

import pytest
import torch

from lfd_torch import GMM, TPGMM
from lfd_torch.mixtures import add_correction, add_tp_correction


@pytest.fixture(scope="module")
def policy(demo_points: torch.Tensor) -> GMM:
    return GMM(5, seed=0).fit(demo_points)


def test_eq6_priors(policy: GMM) -> None:
    alpha = 0.5
    new = add_correction(policy, 0.4, [0.1, 0.2, 0.3], alpha=alpha)
    w = policy.weights
    denom = w.sum() + alpha * w.min()
    torch.testing.assert_close(new.weights[-1], alpha * w.min() / denom)
    torch.testing.assert_close(new.weights[:-1], w / denom)
    torch.testing.assert_close(new.weights.sum(), torch.tensor(1.0, dtype=torch.float64))
    assert new.n_components == 6 and policy.n_components == 5  # a new model; the old one unchanged
    with pytest.raises(ValueError, match=r"alpha must lie in \(0, 1\]"):
        add_correction(policy, 0.4, [0.1, 0.2, 0.3], alpha=0.0)


def test_eq7_eq8_mean_and_covariance(policy: GMM) -> None:
    centres = policy.means[:, 0].sort().values
    x_t = float(0.5 * (centres[1] + centres[2]) + 0.1 * (centres[2] - centres[1]))
    d = min(abs(x_t - float(centres[1])), abs(x_t - float(centres[2])))
    sy = torch.tensor([1e-4, 2e-4, 3e-4], dtype=torch.float64)
    lit = add_correction(policy, x_t, [0.1, 0.2, 0.3], sigma_y=sy)
    torch.testing.assert_close(lit.means[-1], torch.tensor([x_t, 0.1, 0.2, 0.3], dtype=torch.float64))
    expected = torch.diag(torch.cat([torch.tensor([d / 3], dtype=torch.float64), sy]))
    torch.testing.assert_close(lit.covariances[-1], expected)
    std = add_correction(policy, x_t, [0.1, 0.2, 0.3], sigma_y=sy, sigma_x_form="std")
    torch.testing.assert_close(std.covariances[-1][0, 0], torch.tensor((d / 3) ** 2, dtype=torch.float64))


def test_one_sided_and_on_centre(policy: GMM) -> None:
    centres = policy.means[:, 0].sort().values
    beyond = add_correction(policy, float(centres[-1]) + 0.05, [0.0, 0.0, 0.0])
    torch.testing.assert_close(beyond.covariances[-1][0, 0], torch.tensor(0.05 / 3, dtype=torch.float64))
    on = add_correction(policy, float(centres[2]), [0.0, 0.0, 0.0])
    floor = 1e-3 * float(centres[-1] - centres[0])
    torch.testing.assert_close(on.covariances[-1][0, 0], torch.tensor(floor / 3, dtype=torch.float64))


def test_correction_shifts_gmr_only_near_x_tilde() -> None:
    # a known policy: 5 components along time, position linear in time
    tc = torch.tensor([0.1, 0.3, 0.5, 0.7, 0.9], dtype=torch.float64)
    means = torch.stack([tc, tc, -tc, 0.5 * tc], -1)
    cov = torch.diag(torch.tensor([0.005, 1e-4, 1e-4, 1e-4], dtype=torch.float64))
    cov[0, 1:] = cov[1:, 0] = (
        torch.tensor([1.0, -1.0, 0.5], dtype=torch.float64) * 0.5 * (0.005 * 1e-4) ** 0.5
    )
    policy = GMM.from_params(torch.full((5,), 0.2, dtype=torch.float64), means, cov.expand(5, 4, 4))
    t = torch.linspace(0, 1, 201, dtype=torch.float64)
    before, _ = policy.predict(t, [0], [1, 2, 3])
    x_t, i = 0.45, 90
    target = before[i] + torch.tensor([0.05, -0.05, 0.05], dtype=torch.float64)
    sy = torch.full((3,), 1e-6, dtype=torch.float64)
    after, _ = add_correction(policy, x_t, target, sigma_y=sy).predict(t, [0], [1, 2, 3])
    sharp, _ = add_correction(policy, x_t, target, sigma_y=sy, sigma_x_form="std").predict(t, [0], [1, 2, 3])
    gap_before = float((before[i] - target).norm())
    assert float((after[i] - target).norm()) < 0.8 * gap_before  # moves toward it
    # the 3-sigma reading gives a narrower, taller time Gaussian: it pulls harder at x~
    assert float((sharp[i] - target).norm()) < float((after[i] - target).norm())
    # 3-sigma reading: the shift is local to x~ (nothing beyond 0.1 from it)
    sharp_shift = (sharp - before).norm(dim=-1)
    assert float(sharp_shift[(t - x_t).abs() > 0.1].max()) < 1e-3 * float(sharp_shift[i])
    # literal eq. 8 with x in [0, 1]: variance d / 3 = 0.0167 (std 0.13) is far wider than the
    # components (std 0.07), so the correction acts over +-3 std of itself, not at x~ only
    shift = (after - before).norm(dim=-1)
    reach = 3 * (0.05 / 3) ** 0.5
    assert float(shift[(t - x_t).abs() > reach].max()) < 0.1 * float(shift.max())


def test_tp_correction_projects_into_frames() -> None:
    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 100, dtype=torch.float64)
    x = torch.stack([t, t + 0.01 * torch.randn(100, generator=g, dtype=torch.float64), 0.5 * t], -1)
    a = torch.eye(3, dtype=torch.float64).repeat(2, 1, 1)
    a[1, 1:, 1:] = torch.tensor([[0.0, -1.0], [1.0, 0.0]], dtype=torch.float64)
    b = torch.tensor([[0.0, 0.0, 0.0], [0.0, 1.0, 0.5]], dtype=torch.float64)
    local = torch.linalg.solve(a.unsqueeze(1), (x.unsqueeze(0) - b.unsqueeze(1)).unsqueeze(-1)).squeeze(-1)
    tp = TPGMM(4, seed=0).fit(local)
    y = torch.tensor([0.7, 0.1], dtype=torch.float64)
    new = add_tp_correction(tp, 0.5, y, a, b, sigma_y=torch.tensor([1e-4, 2e-4], dtype=torch.float64))
    world = torch.tensor([0.5, 0.7, 0.1], dtype=torch.float64)
    for j in range(2):
        back = a[j] @ new.means[j, -1] + b[j]
        torch.testing.assert_close(back, world)
        cov_w = a[j] @ new.covariances[j, -1] @ a[j].T
        torch.testing.assert_close(cov_w[1:, 1:], torch.diag(torch.tensor([1e-4, 2e-4], dtype=torch.float64)))
    torch.testing.assert_close(new.weights.sum(), torch.tensor(1.0, dtype=torch.float64))
    mean, _ = new.predict(torch.tensor([0.5], dtype=torch.float64), a, b, [0], [1, 2])
    old, _ = tp.predict(torch.tensor([0.5], dtype=torch.float64), a, b, [0], [1, 2])
    assert float((mean[0] - y).norm()) < float((old[0] - y).norm())


def test_a_second_correction_at_the_same_x_takes_its_width_from_the_original_centres(policy: GMM) -> None:
    # eq. 8: x~^- / x~^+ are "in the centers of the original GMM"; a corrected model's own centres
    # include the first correction's x~, which would shrink a second correction there to the floor
    centres = policy.means[:, 0].sort().values
    x_t = float(0.5 * (centres[1] + centres[2]) + 0.1 * (centres[2] - centres[1]))
    once = add_correction(policy, x_t, [0.1, 0.2, 0.3], sigma_x_form="std")
    k = policy.n_components
    twice = add_correction(once, x_t, [0.1, 0.2, 0.3], sigma_x_form="std", original_components=k)
    assert twice.n_components == policy.n_components + 2
    torch.testing.assert_close(twice.covariances[-1][0, 0], once.covariances[-1][0, 0])
    with pytest.raises(ValueError, match="original_components"):
        add_correction(once, x_t, [0.1, 0.2, 0.3], original_components=0)


def test_a_second_tp_correction_at_the_same_x_takes_its_width_from_the_original_centres() -> None:
    # the TP-GMM form of eq. 8 must also read x~^- / x~^+ from the original centres only
    g = torch.Generator().manual_seed(0)
    t = torch.linspace(0, 1, 100, dtype=torch.float64)
    x = torch.stack([t, t + 0.01 * torch.randn(100, generator=g, dtype=torch.float64), 0.5 * t], -1)
    a = torch.eye(3, dtype=torch.float64).unsqueeze(0)
    b = torch.tensor([[0.0, 0.3, -0.2]], dtype=torch.float64)
    tp = TPGMM(4, seed=0).fit((x - b).unsqueeze(0))
    centres = tp.means[0, :, 0].sort().values
    x_t = float(0.5 * (centres[1] + centres[2]) + 0.1 * (centres[2] - centres[1]))
    y = [0.4, 0.1]
    once = add_tp_correction(tp, x_t, y, a, b, sigma_x_form="std")
    twice = add_tp_correction(once, x_t, y, a, b, sigma_x_form="std", original_components=tp.n_components)
    assert twice.n_components == tp.n_components + 2
    torch.testing.assert_close(twice.covariances[0, -1, 0, 0], once.covariances[0, -1, 0, 0])
    with pytest.raises(ValueError, match="original_components"):
        add_tp_correction(once, x_t, y, a, b, original_components=0)
