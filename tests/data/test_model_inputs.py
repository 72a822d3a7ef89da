"""Helpers that turn a set into model inputs: resampling, aligned batches, phase splits, task frames."""

from __future__ import annotations

import hypothesis.strategies as st
import pytest
import torch
from hypothesis import given

from lfd_torch.data import (
    DemonstrationSet,
    Pose,
    aligned_batch,
    demonstration_in_frame,
    project_points,
    resample,
    resample_demonstration,
    resample_quaternions,
    split_phases,
    synthetic_set,
    task_frame_params,
)
from lfd_torch.geometry import quat_mul, quat_to_matrix


@given(st.integers(1, 40), st.integers(1, 60))
def test_resample_endpoints_and_linear_exactness(n, length):
    t = torch.linspace(0, 1, n, dtype=torch.float64)
    values = torch.stack([3 * t + 1, -2 * t], dim=-1)
    out = resample(values, length)
    assert out.shape == (length, 2)
    torch.testing.assert_close(out[0], values[0])
    if n > 1 and length > 1:
        torch.testing.assert_close(out[-1], values[-1])
        s = torch.linspace(0, 1, length, dtype=torch.float64)
        torch.testing.assert_close(out, torch.stack([3 * s + 1, -2 * s], dim=-1))  # linear data stays linear


def test_resample_quaternions_unit_and_consistent():
    d = synthetic_set(1, 37)[0]
    q = resample_quaternions(d.ee_quaternion.double(), 100)
    torch.testing.assert_close(q.norm(dim=-1), torch.ones(100, dtype=torch.float64))
    assert bool(((q[1:] * q[:-1]).sum(-1) >= 0).all())
    torch.testing.assert_close(q[-1], d.ee_quaternion[-1].double())


def test_resample_demonstration():
    d = synthetic_set(1, 30, fps=10)[0]
    r = resample_demonstration(d, 61)
    assert len(r) == 61 and r.timestamps[0] == d.timestamps[0] and r.timestamps[-1] == d.timestamps[-1]
    assert r.phase[0] == 0 and r.phase[-1] == 1 and bool(r.done[-1]) and not bool(r.done[:-1].any())
    assert r.goal_pose is d.goal_pose and r.task == d.task


def test_aligned_batch_shapes_and_columns():
    ds = synthetic_set(4, (20, 35), seed=1)
    b = aligned_batch(ds, ["ee_position", "ee_quaternion", "wrench", "phase"], length=50)
    assert b.values.shape == (4, 50, 1 + 3 + 4 + 6 + 1)
    assert b.columns["ee_quaternion"] == slice(4, 8) and b.lengths.tolist() == ds.lengths.tolist()
    torch.testing.assert_close(b.field("time")[0, :, 0], torch.linspace(0, 1, 50))
    torch.testing.assert_close(b.field("ee_position")[2, 0], ds[2].ee_position[0])
    same = aligned_batch(ds, ["ee_position"], time=None)
    assert same.values.shape == (4, int(ds.lengths.max()), 3)
    secs = aligned_batch(ds, ["ee_position"], time="seconds")
    assert float(secs.time[-1]) == pytest.approx(sum(d.duration for d in ds) / 4, rel=1e-6)
    with pytest.raises(ValueError, match="no field 'missing'"):
        aligned_batch(ds, ["missing"])


def test_projection_into_frames():
    ds = synthetic_set(2, 25, seed=2)
    d = ds[0]
    local = demonstration_in_frame(d, "goal_pose")
    r = d.goal_pose.rotation_matrix()
    expected = (d.ee_position - d.goal_pose.position) @ r  # R^T (p - t), row vectors
    torch.testing.assert_close(local.ee_position, expected)
    torch.testing.assert_close(project_points(d.ee_position, d.goal_pose), expected)
    torch.testing.assert_close(local.goal_pose.position, torch.zeros(3), atol=1e-6, rtol=0)
    # orientations: R(q_local) = R_f^T R(q)
    torch.testing.assert_close(
        quat_to_matrix(local.ee_quaternion), r.T @ quat_to_matrix(d.ee_quaternion), atol=1e-5, rtol=0
    )
    torch.testing.assert_close(local.wrench[:, :3], d.wrench[:, :3] @ r)
    b = aligned_batch(ds, ["ee_position"], frame="goal_pose", time=None)
    torch.testing.assert_close(b.values[0], expected)


def test_split_phases():
    ds = synthetic_set(3, 20)
    parts = split_phases(ds)
    assert set(parts) == {"approaching", "assembling"}
    for d, a, s in zip(ds, parts["approaching"], parts["assembling"], strict=True):
        assert len(a) + len(s) == len(d) and bool((a.phase == 0).all()) and bool((s.phase == 1).all())
        assert torch.equal(s.ee_position[0], d.switch_pose.position)
    # a phase that returns gives two segments
    d = ds[0].replace(phase=torch.tensor([0] * 5 + [1] * 10 + [0] * 5))
    again = split_phases(DemonstrationSet([d], fps=ds.fps))
    assert [len(x) for x in again["approaching"]] == [5, 5]
    with pytest.raises(ValueError, match="no phase labels"):
        split_phases(DemonstrationSet([ds[0].replace(phase=None, phase_names=None)], fps=ds.fps))


def test_task_frame_params_project_like_pose():
    ds = synthetic_set(2, 15, seed=5)
    a, b = task_frame_params(ds, ("initial_pose", "goal_pose"))
    assert a.shape == (2, 2, 4, 4) and b.shape == (2, 2, 4)
    d = ds[1]
    xi = torch.cat([d.timestamps[:, None], d.ee_position], dim=-1)
    local = torch.linalg.solve(a[1, 1], (xi - b[1, 1]).T).T
    torch.testing.assert_close(local[:, 0], d.timestamps)
    torch.testing.assert_close(local[:, 1:], d.goal_pose.to_local(d.ee_position), atol=1e-5, rtol=0)
    a3, b3 = task_frame_params(ds, ("goal_pose",), with_time=False)
    assert a3.shape == (2, 1, 3, 3)


def test_pose_quaternion_composition_matches_matrices():
    q1 = torch.tensor([0.9, 0.1, -0.3, 0.2])
    q2 = torch.tensor([0.2, 0.7, 0.1, -0.4])
    q1, q2 = q1 / q1.norm(), q2 / q2.norm()
    torch.testing.assert_close(quat_to_matrix(quat_mul(q1, q2)), quat_to_matrix(q1) @ quat_to_matrix(q2))
    p = Pose(torch.zeros(3), q1)
    torch.testing.assert_close(p.to_world(torch.eye(3)), quat_to_matrix(q1).T)
