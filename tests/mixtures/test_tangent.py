"""Tangent-space GMM / GMR on S^3: orientation regressed from position (seed 000 eq. 5-7)."""

from __future__ import annotations

import math

import pytest
import torch

from lfd_torch.geometry import log_map, quat_angle, quat_exp, quat_mul, random_quat
from lfd_torch.mixtures import GMM
from lfd_torch.mixtures.tangent import TangentGMM, TangentPrediction

F64 = torch.float64


def demo_data(n_demos: int = 5, n: int = 60, seed: int = 0):
    """Positions approaching a goal along z; orientation converging to the goal's as z -> 0."""
    g = torch.Generator().manual_seed(seed)
    goal = random_quat(generator=g, dtype=F64)
    z = torch.linspace(0.2, 0.0, n, dtype=F64).repeat(n_demos)
    xy = 0.01 * torch.randn(n_demos * n, 2, generator=g, dtype=F64)
    pos = torch.cat((xy, z[:, None]), -1)
    # frame-relative offset shrinking with height: eta = z * (1.5, -0.8, 0.4) + noise
    eta = z[:, None] * torch.tensor([1.5, -0.8, 0.4], dtype=F64) + 1e-3 * torch.randn(
        n_demos * n, 3, generator=g, dtype=F64
    )
    q = quat_mul(goal, quat_exp(eta))
    return pos, q, goal


@pytest.mark.parametrize("form", ["frame", "world"])
def test_fit_predict_recovers_orientation(form):
    pos, q, goal = demo_data()
    model = TangentGMM(n_components=4, form=form, seed=0).fit(pos, q, q_a=goal)
    pred = model.predict(pos)
    assert isinstance(pred, TangentPrediction)
    assert (
        pred.quaternion.shape == (300, 4)
        and pred.tangent.shape == (300, 3)
        and pred.covariance.shape == (300, 3, 3)
    )
    err = quat_angle(pred.quaternion, q)
    assert float(err.max()) < 0.02  # rad
    assert torch.allclose(pred.quaternion.norm(dim=-1), torch.ones(300, dtype=F64))
    assert torch.allclose(pred.tangent, log_map(pred.quaternion, goal, form=form), atol=1e-10)
    assert bool((torch.linalg.eigvalsh(pred.covariance) > 0).all())
    # at the goal position the orientation is the goal's
    at_goal = model.predict(torch.tensor([[0.0, 0.0, 0.0]], dtype=F64))
    assert float(quat_angle(at_goal.quaternion[0], goal)) < 5e-3


def test_default_auxiliary_is_chordal_mean_and_signs_do_not_matter():
    pos, q, _ = demo_data(seed=1)
    flips = torch.where(
        torch.rand(q.shape[0], 1, generator=torch.Generator().manual_seed(3)) < 0.5, -1.0, 1.0
    )
    a = TangentGMM(3, seed=0).fit(pos, q)
    b = TangentGMM(3, seed=0).fit(pos, q * flips.to(F64))
    assert torch.allclose(a.q_a, b.q_a, atol=1e-12)
    pa, pb = a.predict(pos[:50]), b.predict(pos[:50])
    assert torch.allclose(pa.quaternion, pb.quaternion, atol=1e-9)


def test_frame_form_generalises_to_a_rotated_goal_world_form_does_not():
    pos, q, goal = demo_data(seed=2)
    rot = quat_exp(torch.tensor([0.0, 0.0, 0.6], dtype=F64))  # the goal turns by 69 degrees about z
    new_goal = quat_mul(rot, goal)
    frame = TangentGMM(4, form="frame", seed=0).fit(pos, q, q_a=goal)
    world = TangentGMM(4, form="world", seed=0).fit(pos, q, q_a=goal)
    # ground truth: the same offsets relative to the rotated goal
    expect = quat_mul(new_goal, quat_mul(torch.cat((goal[:1], -goal[1:])), q))
    e_frame = quat_angle(frame.predict(pos, q_a=new_goal).quaternion, expect)
    e_world = quat_angle(world.predict(pos, q_a=new_goal).quaternion, expect)
    assert float(e_frame.max()) < 0.02
    assert float(e_world.max()) > 0.1


def test_gradients_through_gmr_and_from_params():
    g = torch.Generator().manual_seed(4)
    K, D = 3, 5  # 2 inputs + 3 tangent dims
    means = torch.randn(K, D, generator=g, dtype=F64) * 0.3
    L = torch.randn(K, D, D, generator=g, dtype=F64) * 0.2
    covs = L @ L.transpose(-1, -2) + 0.1 * torch.eye(D, dtype=F64)
    weights = torch.tensor([0.2, 0.5, 0.3], dtype=F64)
    goal = random_quat(generator=g, dtype=F64)
    x = (0.3 * torch.randn(4, 2, generator=g, dtype=F64)).requires_grad_(True)
    m = means.clone().requires_grad_(True)

    def f(xq, mu):
        model = TangentGMM.from_gmm(GMM.from_params(weights, mu, covs), goal, n_inputs=2)
        p = model.predict(xq)
        return p.quaternion, p.covariance

    assert torch.autograd.gradcheck(f, (x, m))


def test_sum_h2_covariance_option_and_save_load(tmp_path):
    pos, q, goal = demo_data(seed=5)
    model = TangentGMM(3, seed=0).fit(pos, q, q_a=goal)
    exact = model.predict(pos[:20])
    paper = model.predict(pos[:20], covariance="sum_h2")
    assert torch.allclose(exact.tangent, paper.tangent)
    assert not torch.allclose(exact.covariance, paper.covariance)
    path = tmp_path / "tangent.pt"
    model.save(path)
    loaded = TangentGMM.load(path)
    assert loaded.form == "frame" and loaded.n_inputs == 3
    assert torch.allclose(loaded.predict(pos[:20]).quaternion, exact.quaternion, atol=1e-12)


def test_float32_and_one_dimensional_inputs():
    pos, q, goal = demo_data(seed=6)
    model = TangentGMM(2, seed=0).fit(pos[:, 2].float(), q.float(), q_a=goal.float())
    p = model.predict(torch.linspace(0, 0.2, 7))
    assert p.quaternion.dtype == torch.float32 and p.quaternion.shape == (7, 4)
    assert float(quat_angle(p.quaternion[0], goal.float())) < 0.02


def test_bad_inputs():
    pos, q, goal = demo_data(n_demos=1, n=20)
    with pytest.raises(ValueError, match=r"quaternions must have shape \(20, 4\)"):
        TangentGMM(2).fit(pos, q[:10])
    with pytest.raises(ValueError, match="unit quaternions"):
        TangentGMM(2).fit(pos, 2 * q)
    with pytest.raises(ValueError, match="NaN"):
        TangentGMM(2).fit(pos * math.nan, q)
    with pytest.raises(ValueError, match="form"):
        TangentGMM(2, form="body")
    with pytest.raises(RuntimeError, match="not fitted"):
        TangentGMM(2).predict(pos)
    model = TangentGMM(2, seed=0).fit(pos, q, q_a=goal)
    with pytest.raises(ValueError, match=r"x_in must have shape \(M, 3\)"):
        model.predict(pos[:, :2])
