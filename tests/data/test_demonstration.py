"""The containers: construction, validation errors, set consistency, small utilities."""

from __future__ import annotations

import subprocess
import sys

import hypothesis.strategies as st
import numpy as np
import pytest
import torch
from hypothesis import given

from lfd_torch.data import Demonstration, DemonstrationSet, Pose, align_quaternion_signs, synthetic_set
from lfd_torch.geometry import quat_to_matrix

from .conftest import make_demo


def test_import_does_not_import_lerobot():
    code = "import sys, lfd_torch.data; assert 'lerobot' not in sys.modules, 'lerobot imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_minimal_and_optional_fields():
    d = Demonstration(timestamps=[0.0, 0.1, 0.2])
    assert len(d) == 3 and d.timestamps.dtype == torch.float32
    assert d.wrench is None and d.joint_positions is None and d.success is None and d.initial_pose is None
    assert d.present_fields() == ()


def test_full_synthetic_demo_fields():
    d = synthetic_set(1, 50)[0]
    assert d.timestamps.shape == (50,)
    assert d.joint_positions.shape == (50, 7) and d.ee_position.shape == (50, 3)
    assert d.ee_quaternion.shape == (50, 4) and d.wrench.shape == (50, 6)
    assert d.phase.dtype == torch.int64 and d.phase_names == ("approaching", "assembling")
    assert isinstance(d.success, bool) and d.switch_pose is not None
    # the switch pose is the measured EE pose at the first step of the second phase
    k = int(torch.nonzero(d.phase)[0])
    assert torch.equal(d.switch_pose.position, d.ee_position[k])


def test_numpy_and_float64_inputs_keep_float_dtype():
    d = make_demo(4, ee_position=np.zeros((4, 3)), timestamps=np.arange(4) / 10.0)
    assert d.ee_position.dtype == torch.float64 and d.timestamps.dtype == torch.float64


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("ee_position", torch.zeros(5, 4), "ee_position: expected shape (T, 3) with T = 5"),
        ("ee_position", torch.zeros(4, 3), "ee_position: expected shape (T, 3) with T = 5"),
        ("ee_quaternion", torch.zeros(5, 3), "ee_quaternion: expected shape (T, 4)"),
        ("wrench", torch.zeros(5, 5), "wrench: expected shape (T, 6)"),
        ("joint_positions", torch.zeros(5), "joint_positions: expected shape (T, J)"),
        ("action", torch.zeros(5, 2, 2), "action: expected shape (T, A)"),
        ("reward", torch.zeros(5, 1), "reward: expected shape (T)"),
        ("done", torch.zeros(4, dtype=torch.bool), "done: expected shape (T,)"),
        ("phase", torch.zeros(5, 1, dtype=torch.long), "phase: expected shape (T,)"),
        ("timestamps", torch.zeros(5, 1), "timestamps: expected shape (T,)"),
    ],
)
def test_shape_errors_name_field_and_shape(field, value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_demo(5, **{field: value})


@pytest.mark.parametrize(
    "field", ["ee_position", "wrench", "joint_positions", "action", "reward", "timestamps"]
)
def test_nan_rejected(field):
    shapes = {
        "ee_position": (5, 3),
        "wrench": (5, 6),
        "joint_positions": (5, 7),
        "action": (5, 2),
        "reward": (5,),
    }
    value = torch.arange(5, dtype=torch.float32) / 10 if field == "timestamps" else torch.zeros(shapes[field])
    value = value.clone()
    value.view(-1)[3] = float("nan")
    with pytest.raises(ValueError, match=f"{field}: contains NaN"):
        make_demo(5, **{field: value})


def test_quaternion_checks():
    q = torch.tensor([[1.0, 0, 0, 0]]).repeat(5, 1)
    with pytest.raises(ValueError, match="unit quaternions"):
        make_demo(5, ee_quaternion=q * 1.1)
    flipped = q.clone()
    flipped[3] *= -1
    with pytest.raises(ValueError, match="hemisphere-consistent"):
        make_demo(5, ee_quaternion=flipped)
    assert make_demo(5, ee_quaternion=align_quaternion_signs(flipped)).ee_quaternion[3, 0] == 1


def test_other_errors():
    with pytest.raises(ValueError, match="strictly increasing"):
        make_demo(3, timestamps=torch.tensor([0.0, 0.2, 0.1]))
    with pytest.raises(ValueError, match="out of range for phase_names"):
        make_demo(3, phase=torch.tensor([0, 1, 2]), phase_names=("a", "b"))
    with pytest.raises(ValueError, match="given without phase"):
        make_demo(3, phase_names=("a",))
    with pytest.raises(TypeError, match="phase: expected integer"):
        make_demo(3, phase=torch.zeros(3))
    with pytest.raises(TypeError, match="done: expected a bool"):
        make_demo(3, done=torch.tensor([0.0, 0.5, 1.0]))
    with pytest.raises(TypeError, match="success: expected bool"):
        make_demo(3, success="yes")
    with pytest.raises(TypeError, match="task: expected a str"):
        make_demo(3, task=3)
    with pytest.raises(ValueError, match=r"extras\['x'\]: expected shape \(T, ...\)"):
        make_demo(3, extras={"x": torch.zeros(2)})
    with pytest.raises(ValueError, match="joint fields must share"):
        make_demo(3, joint_positions=torch.zeros(3, 7), joint_velocities=torch.zeros(3, 6))
    with pytest.raises(ValueError, match="Pose.quaternion: expected a unit"):
        make_demo(3, goal_pose=([0, 0, 0], [2.0, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"Pose.position: expected shape \(3,\)"):
        Pose(torch.zeros(2), torch.tensor([1.0, 0, 0, 0]))


def test_conversions():
    d = make_demo(
        3,
        done=[0, 0, 1],
        phase=[0, 0, 1],
        success=torch.tensor(True),
        goal_pose=torch.tensor([1.0, 2, 3, 1, 0, 0, 0]),
    )
    assert d.done.dtype == torch.bool and d.success is True and d.phase_names == ("phase_0", "phase_1")
    assert torch.equal(d.goal_pose.position, torch.tensor([1.0, 2, 3]))


def test_set_consistency_errors():
    a = make_demo(4, wrench=torch.zeros(4, 6))
    with pytest.raises(ValueError, match="episode 1 lacks wrench where episode 0 has it"):
        DemonstrationSet([a, make_demo(4)], fps=10)
    with pytest.raises(ValueError, match="episode 1 has action of shape"):
        DemonstrationSet(
            [make_demo(4, action=torch.zeros(4, 2)), make_demo(4, action=torch.zeros(4, 3))], fps=10
        )
    with pytest.raises(ValueError, match="phase_names"):
        DemonstrationSet(
            [make_demo(4, phase=[0, 0, 1, 1]), make_demo(4, phase=[0, 0, 1, 1], phase_names=("a", "b"))],
            fps=10,
        )
    with pytest.raises(ValueError, match="goal_pose"):
        DemonstrationSet([make_demo(4, goal_pose=([0, 0, 0], [1, 0, 0, 0])), make_demo(4)], fps=10)
    with pytest.raises(ValueError, match="fps"):
        DemonstrationSet([a], fps=0)
    with pytest.raises(TypeError, match="not a Demonstration"):
        DemonstrationSet([a, "b"], fps=10)


def test_set_protocol_and_timing():
    ds = synthetic_set(3, (10, 20), fps=50)
    assert len(ds) == 3 and isinstance(ds[0], Demonstration) and len(ds[1:]) == 2
    assert ds.lengths.tolist() == [len(d) for d in ds] and ds.num_frames == int(ds.lengths.sum())
    assert ds.stack("ee_position").shape == (ds.num_frames, 3)
    ds.check_timing()
    with pytest.raises(ValueError, match="expected 1/fps"):
        DemonstrationSet(list(ds), fps=40).check_timing()
    assert "3 episodes" in repr(ds)


def test_slice_to_equals():
    d = synthetic_set(1, 30)[0]
    s = d.slice(5, 12)
    assert len(s) == 7 and torch.equal(s.timestamps, d.timestamps[5:12]) and s.goal_pose is d.goal_pose
    d64 = d.to(torch.float64)
    assert d64.ee_position.dtype == torch.float64 and d64.phase.dtype == torch.int64
    assert d.equals(d.replace()) and not d.equals(d64)


unit_quats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: sum(x * x for x in v) > 1e-2
)


@given(st.lists(unit_quats, min_size=1, max_size=30))
def test_align_signs_property(qs):
    q = torch.tensor(qs, dtype=torch.float64)
    q = q / q.norm(dim=-1, keepdim=True)
    a = align_quaternion_signs(q)
    assert torch.equal(a[0], q[0])
    assert bool(((a[1:] * a[:-1]).sum(-1) >= 0).all())
    torch.testing.assert_close(quat_to_matrix(a), quat_to_matrix(q))


@given(unit_quats, st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_pose_local_world_inverse(q, t):
    qt = torch.tensor(q, dtype=torch.float64)
    pose = Pose(torch.tensor(t, dtype=torch.float64), qt / qt.norm())
    p = torch.randn(10, 3, dtype=torch.float64)
    torch.testing.assert_close(pose.to_world(pose.to_local(p)), p)
    torch.testing.assert_close(pose.to_local(pose.position[None]), torch.zeros(1, 3, dtype=torch.float64))
    torch.testing.assert_close(Pose.from_vector(pose.to_vector()).to_vector(), pose.to_vector())
