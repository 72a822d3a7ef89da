"""Task frames {A, b} from poses; projection xi^(j) = A_j^-1 (xi - b_j) (seed 000 eq. 2, seed 004 eq. 4)."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from lfd_torch.geometry import (
    block_diag_frames,
    frames_from_poses,
    frames_to_world,
    project_demos_to_frames,
    project_to_frames,
    quat_conj,
    quat_left_matrix,
    quat_mul,
    quat_to_matrix,
    random_quat,
)

F64 = torch.float64


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def test_time_position_frames_match_equation_2():
    g = gen(0)
    J, N = 2, 30
    o = torch.randn(J, 3, generator=g, dtype=F64)
    q = random_quat(J, generator=g, dtype=F64)
    A, b = frames_from_poses(o, q)
    assert A.shape == (J, 4, 4) and b.shape == (J, 4)
    assert torch.equal(A[:, 0, 0], torch.ones(J, dtype=F64)) and torch.equal(
        A[:, 0, 1:], torch.zeros(J, 3, dtype=F64)
    )
    assert torch.allclose(A[:, 1:, 1:], quat_to_matrix(q))
    assert torch.equal(b[:, 0], torch.zeros(J, dtype=F64))
    X = torch.cat(
        (torch.linspace(0, 1, N, dtype=F64)[:, None], torch.randn(N, 3, generator=g, dtype=F64)), -1
    )
    Y = project_to_frames(X, A, b)
    assert Y.shape == (J, N, 4)
    R = quat_to_matrix(q)
    for j in range(J):
        assert torch.allclose(Y[j, :, 0], X[:, 0])  # time untouched
        assert torch.allclose(Y[j, :, 1:], (X[:, 1:] - o[j]) @ R[j], atol=1e-12)  # R^T (x - o)
    assert torch.allclose(frames_to_world(Y, A, b), X.expand(J, N, 4), atol=1e-12)
    # rotation matrices give the same frames
    A2, b2 = frames_from_poses(o, quat_to_matrix(q))
    assert torch.allclose(A2, A) and torch.equal(b2, b)


@pytest.mark.parametrize("quat_block", ["left", "right"])
def test_full_pose_frames_quaternion_block(quat_block):
    """Seed 004 eq. 4: [t, position, quaternion]; the quaternion block yields conj(q_j) * q (left)."""
    g = gen(1)
    J, N = 3, 20
    o = torch.randn(J, 3, generator=g, dtype=F64)
    qj = random_quat(J, generator=g, dtype=F64)
    A, b = frames_from_poses(o, qj, with_quaternion=True, quat_block=quat_block)
    assert A.shape == (J, 8, 8)
    if quat_block == "left":
        assert torch.allclose(A[:, 4:, 4:], quat_left_matrix(qj))
    q = random_quat(N, generator=g, dtype=F64)
    X = torch.cat(
        (torch.rand(N, 1, generator=g, dtype=F64), torch.randn(N, 3, generator=g, dtype=F64), q), -1
    )
    Y = project_to_frames(X, A, b)
    for j in range(J):
        expect = quat_mul(quat_conj(qj[j]), q) if quat_block == "left" else quat_mul(q, quat_conj(qj[j]))
        assert torch.allclose(Y[j, :, 4:], expect, atol=1e-12)
        assert torch.allclose(Y[j, :, 4:].norm(dim=-1), torch.ones(N, dtype=F64))


def test_per_step_frames_and_moving_object_input():
    """Seed 004 experiment 2: time replaced by a moving object's position, seen from each frame."""
    g = gen(2)
    N = 25
    o_cup = torch.randn(N, 3, generator=g, dtype=F64)  # moving frame, per step
    q_cup = random_quat(N, generator=g, dtype=F64)
    cup = frames_from_poses(o_cup, q_cup, input="position", with_quaternion=True)  # (N, 10, 10)
    base = frames_from_poses(torch.zeros(N, 3, dtype=F64), None, input="position", with_quaternion=True)
    A = torch.stack((cup.A, base.A))  # (J=2, N, 10, 10)
    b = torch.stack((cup.b, base.b))
    assert A.shape == (2, N, 10, 10) and b.shape == (2, N, 10)
    ee = torch.randn(N, 3, generator=g, dtype=F64)
    q = random_quat(N, generator=g, dtype=F64)
    X = torch.cat((o_cup, ee, q), -1)  # input = cup position
    Y = project_to_frames(X, A, b)
    assert Y.shape == (2, N, 10)
    assert torch.allclose(Y[0, :, :3], torch.zeros(N, 3, dtype=F64), atol=1e-12)  # the cup seen from itself
    R = quat_to_matrix(q_cup)
    assert torch.allclose(Y[0, :, 3:6], torch.einsum("nji,nj->ni", R, ee - o_cup), atol=1e-12)
    assert torch.allclose(Y[1], X, atol=1e-12)  # identity base frame
    assert torch.allclose(frames_to_world(Y, A, b), X.expand(2, N, 10), atol=1e-12)


def test_batched_demos_and_stacking_for_tpgmm():
    g = gen(3)
    M, J, N = 4, 2, 15
    A, b = frames_from_poses(
        torch.randn(M, J, 3, generator=g, dtype=F64), random_quat(M, J, generator=g, dtype=F64)
    )
    X = torch.randn(M, N, 4, generator=g, dtype=F64)
    Y = project_to_frames(X, A, b)
    assert Y.shape == (M, J, N, 4)
    for m in range(M):
        assert torch.allclose(Y[m], project_to_frames(X[m], A[m], b[m]), atol=1e-12)
    S = project_demos_to_frames(X, A, b)
    assert S.shape == (J, M * N, 4)
    assert torch.allclose(S[:, 2 * N : 3 * N], Y[2], atol=0)


def test_gradcheck_projection_wrt_data_and_frames():
    g = gen(4)
    A, b = frames_from_poses(
        torch.randn(2, 3, generator=g, dtype=F64), random_quat(2, generator=g, dtype=F64)
    )
    A = (A + 0.1 * torch.randn(A.shape, generator=g, dtype=F64)).requires_grad_(True)
    b = b.clone().requires_grad_(True)
    X = torch.randn(5, 4, generator=g, dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(project_to_frames, (X, A, b))
    Ap = A.detach()[:, None].expand(2, 5, 4, 4).clone().requires_grad_(True)
    bp = b.detach()[:, None].expand(2, 5, 4).clone().requires_grad_(True)
    assert torch.autograd.gradcheck(project_to_frames, (X, Ap, bp))


def test_float32_and_block_diag():
    A, b = frames_from_poses(torch.zeros(2, 3), random_quat(2))
    assert A.dtype == torch.float32
    Y = project_to_frames(torch.randn(7, 4), A, b)
    assert Y.dtype == torch.float32 and Y.shape == (2, 7, 4)
    A2, b2 = block_diag_frames((torch.eye(2), torch.ones(2)), (3 * torch.eye(1), torch.zeros(1)))
    assert torch.equal(A2, torch.diag(torch.tensor([1.0, 1.0, 3.0])))
    assert torch.equal(b2, torch.tensor([1.0, 1.0, 0.0]))


def test_bad_frames_give_clear_errors():
    A, b = frames_from_poses(torch.zeros(2, 3), None)
    with pytest.raises(ValueError, match=r"frames do not match the data"):
        project_to_frames(torch.zeros(10, 5), A, b)
    with pytest.raises(ValueError, match=r"expected A \(\.\.\., J, 4, 4\) and b \(\.\.\., J, 4\)"):
        project_to_frames(torch.zeros(10, 4), A, b[:1])
    with pytest.raises(ValueError, match=r"\(\.\.\., J, 10, 4, 4\)"):
        project_to_frames(torch.zeros(10, 4), A[:, None].expand(2, 9, 4, 4), b[:, None].expand(2, 9, 4))
    with pytest.raises(ValueError, match="NaN"):
        project_to_frames(torch.full((3, 4), float("nan")), A, b)
    with pytest.raises(ValueError, match="singular"):
        project_to_frames(torch.zeros(3, 4), torch.zeros(2, 4, 4), b)
    with pytest.raises(ValueError, match="unit quaternions"):
        frames_from_poses(torch.zeros(2, 3), torch.ones(2, 4))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        frames_from_poses(torch.zeros(2, 4))
    with pytest.raises(ValueError, match="rotation matrices"):
        frames_from_poses(torch.zeros(2, 3), torch.ones(2, 3, 3))
    with pytest.raises(ValueError, match="input"):
        frames_from_poses(torch.zeros(2, 3), input="velocity")


@given(st.integers(1, 3), st.integers(1, 6), st.integers(0, 10_000))
def test_property_projection_round_trip(J, N, seed):
    g = gen(seed)
    A, b = frames_from_poses(
        torch.randn(J, N, 3, generator=g, dtype=F64),
        random_quat(J, N, generator=g, dtype=F64),
        with_quaternion=True,
    )
    X = torch.randn(N, 8, generator=g, dtype=F64)
    Y = project_to_frames(X, A, b)
    assert torch.allclose(frames_to_world(Y, A, b), X.expand(J, N, 8), atol=1e-10)
    # rigid frames: the distance to the frame origin and the quaternion norm are preserved at every step
    assert torch.allclose(Y[..., 1:4].norm(dim=-1), (X[:, 1:4] - b[..., 1:4]).norm(dim=-1), atol=1e-10)
    assert torch.allclose(Y[..., 4:].norm(dim=-1), X[:, 4:].norm(dim=-1).expand(J, N), atol=1e-10)
