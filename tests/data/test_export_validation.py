"""Export validates exactly what import validates, before anything is written (issue 9, items 1-2).

A container edited in place after construction, or a field reassigned, must never reach the disk in a
form that :func:`import_lerobot` refuses or reads back as a different value; an existing dataset under
``overwrite=True`` stays intact and readable.
"""

from __future__ import annotations

from pathlib import Path

import hypothesis.strategies as st
import pytest
import torch
from hypothesis import event, given, settings

from lfd_torch.data import (
    Demonstration,
    DemonstrationSet,
    LeRobotFormatError,
    Pose,
    export_lerobot,
    import_lerobot,
    synthetic_set,
)

from .conftest import make_demo


def _with_extras(ds: DemonstrationSet) -> DemonstrationSet:
    g = torch.Generator().manual_seed(0)
    demos = [d.replace(extras={"gripper": torch.rand(len(d), 2, generator=g)}) for d in ds]
    return DemonstrationSet(demos, fps=ds.fps, robot_type=ds.robot_type)


def _good() -> DemonstrationSet:
    return _with_extras(synthetic_set(3, 40, seed=2))


def _swap_timestamps(ds: DemonstrationSet) -> None:
    ts = ds[1].timestamps
    ts[[3, 4]] = ts[[4, 3]].clone()


#: In-place corruptions of episode 1 and the error each must raise at export.
CORRUPTIONS = {
    "nan_position": (lambda ds: ds[1].ee_position.__setitem__((7, 2), float("nan")), r"ee_position.*NaN"),
    "non_unit_quaternion": (lambda ds: ds[1].ee_quaternion[5].mul_(3), r"ee_quaternion.*norm 3"),
    "phase_7": (lambda ds: ds[1].phase.__setitem__(3, 7), r"phase: label 7 out of range"),
    "phase_minus_1": (lambda ds: ds[1].phase.__setitem__(3, -1), r"phase: labels must be >= 0"),
    "zero_goal_quaternion": (lambda ds: ds[1].goal_pose.quaternion.zero_(), r"goal_pose.*norm 0"),
    "swapped_timestamps": (_swap_timestamps, r"timestamps: must be strictly increasing"),
    "nan_extras": (
        lambda ds: ds[1].extras["gripper"].__setitem__((4, 1), float("nan")),
        r"extras\['gripper'\].*NaN",
    ),
}


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("tolerance_s", [1e-4, None])
@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_corrupted_container_is_refused_and_previous_dataset_kept(tmp_path, name, tolerance_s):
    corrupt, message = CORRUPTIONS[name]
    dest = tmp_path / "out"
    good = _good()
    good.to_lerobot(dest)
    before = _snapshot(dest)

    bad = _good()
    corrupt(bad)
    with pytest.raises(ValueError, match=rf"to_lerobot: episode 1: .*{message}"):
        bad.to_lerobot(dest, overwrite=True, tolerance_s=tolerance_s)
    assert _snapshot(dest) == before
    assert import_lerobot(dest).equals(good)
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "nothing written next to the destination"

    fresh = tmp_path / "fresh"
    with pytest.raises(ValueError, match=message):
        bad.to_lerobot(fresh, tolerance_s=tolerance_s)
    assert not fresh.exists()


#: Reassignments that changed value on the way to disk before issue 9.
REASSIGNMENTS = {
    "success_string": (lambda ds: setattr(ds[0], "success", "no"), TypeError, r"success: expected bool"),
    "done_half": (
        lambda ds: setattr(ds[0], "done", torch.full((len(ds[0]),), 0.5)),
        TypeError,
        r"done: expected a bool tensor",
    ),
    "ee_position_more_rows": (
        lambda ds: setattr(ds[0], "ee_position", torch.zeros(len(ds[0]) + 5, 3)),
        ValueError,
        r"ee_position: expected shape \(T, 3\) with T = 40 \(from timestamps\), got \(45, 3\)",
    ),
    "phase_float": (
        lambda ds: setattr(ds[0], "phase", ds[0].phase.double() + 0.5),
        TypeError,
        r"phase: expected integer phase labels",
    ),
    "success_float_tensor": (
        lambda ds: setattr(ds[0], "success", torch.tensor(0.3)),
        TypeError,
        r"success: expected bool",
    ),
    "task_not_str": (lambda ds: setattr(ds[0], "task", 3), TypeError, r"task: expected a str"),
    "goal_pose_not_pose": (
        lambda ds: setattr(ds[0], "goal_pose", "hole"),
        TypeError,
        r"Demonstration.goal_pose",
    ),
    "fps_zero": (lambda ds: setattr(ds, "fps", 0), ValueError, r"fps: expected a positive number"),
}


@pytest.mark.parametrize("name", list(REASSIGNMENTS))
def test_reassigned_field_is_refused(tmp_path, name):
    change, error, message = REASSIGNMENTS[name]
    ds = synthetic_set(2, 40, seed=2)
    change(ds)
    with pytest.raises(error, match=message):
        ds.to_lerobot(tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_float32_rounding_that_breaks_a_field_is_refused(tmp_path):
    """Validation runs on the values as written (float32), not on the container's float64 ones."""
    far = synthetic_set(1, 10, dtype=torch.float64)
    far[0].ee_position[2, 0] = 1e39  # finite in float64, inf in float32
    with pytest.raises(ValueError, match=r"episode 0: .*observation.ee_position.*infinite"):
        far.to_lerobot(tmp_path / "a")
    t = 1e5 + torch.arange(6, dtype=torch.float64) * 1e-4  # strictly increasing in float64 only
    demo = make_demo(6, timestamps=t, ee_position=torch.zeros(6, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match=r"episode 0: .*timestamps: must be strictly increasing"):
        DemonstrationSet([demo], fps=10_000).to_lerobot(tmp_path / "b", tolerance_s=None)
    assert list(tmp_path.iterdir()) == []


def test_validate_names_the_episode():
    ds = synthetic_set(3, 10, seed=1)
    ds.validate()
    ds[2].wrench[1, 4] = float("inf")
    with pytest.raises(ValueError, match=r"episode 2: Demonstration.wrench: contains non-finite"):
        ds.validate()


def test_float_column_mapped_to_done_or_success_is_refused(tmp_path):
    root = synthetic_set(2, 12, seed=5).to_lerobot(tmp_path / "r")  # rewards are negative floats
    with pytest.raises(LeRobotFormatError, match=r"episode 0: Demonstration.done: expected a bool tensor"):
        import_lerobot(root, features={"next.reward": "done"})
    with pytest.raises(LeRobotFormatError, match=r"episode 0: Demonstration.success: expected bool"):
        import_lerobot(root, features={"next.reward": "success"})
    back = import_lerobot(root, features={"next.done": "done", "episode.success": "success"})
    assert back[0].done.dtype == torch.bool and back[0].success is not None


def test_extra_named_like_an_imported_key_is_refused(tmp_path):
    """``next.success`` is read back as ``success`` when the episode has none: it would change field."""
    d = make_demo(6, extras={"next.success": torch.ones(6, dtype=torch.bool)})
    with pytest.raises(ValueError, match=r"extras key 'next.success' is reserved"):
        DemonstrationSet([d], fps=10).to_lerobot(tmp_path / "x")
    assert list(tmp_path.iterdir()) == []


def test_complex_extra_is_refused(tmp_path):
    with pytest.raises(TypeError, match=r"extras\['z'\]: expected a real .*complex64"):
        make_demo(6, extras={"z": torch.ones(6, dtype=torch.complex64)})
    d = make_demo(6, extras={"z": torch.ones(6)})
    d.extras["z"] = torch.full((6,), 1 + 2j)  # edited after construction
    with pytest.raises(TypeError, match=r"episode 0: .*extras\['z'\]: expected a real"):
        DemonstrationSet([d], fps=10).to_lerobot(tmp_path / "x")


def test_half_precision_extras_come_back_as_float32(tmp_path):
    g = torch.Generator().manual_seed(0)
    extras = {"h": torch.randn(6, 2, generator=g).half(), "b": torch.randn(6, generator=g).bfloat16()}
    ds = DemonstrationSet([make_demo(6, extras=extras)], fps=10)
    back = import_lerobot(ds.to_lerobot(tmp_path / "x"))[0].extras
    assert back["h"].dtype == back["b"].dtype == torch.float32
    assert torch.equal(back["h"], extras["h"].float()) and torch.equal(back["b"], extras["b"].float())


def test_export_refuses_what_would_read_back_different(tmp_path, monkeypatch):
    """The last guard: the episode rebuilt from the arrays to be written must equal the container (up to
    float32 rounding); here the importer's builder is made to lose a value, as a future bug might."""
    from lfd_torch.data import lerobot_import

    build = lerobot_import.episode_from_columns

    def lossy(columns, *args, **kwargs):
        d = build(columns, *args, **kwargs)
        return d.replace(reward=d.reward.abs())

    monkeypatch.setattr(lerobot_import, "episode_from_columns", lossy)
    with pytest.raises(ValueError, match=r"to_lerobot: episode 0: reward would change on the way to disk"):
        synthetic_set(1, 10).to_lerobot(tmp_path / "x")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------- property test
def _base_demo(n: int, seed: int, task: str) -> Demonstration:
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(4, generator=g)
    q = q / q.norm()
    goal_q = torch.randn(4, generator=g)
    return Demonstration(
        timestamps=torch.arange(n, dtype=torch.float32) / 20,
        joint_positions=torch.randn(n, 2, generator=g),
        ee_position=torch.randn(n, 3, generator=g),
        ee_quaternion=q.repeat(n, 1),
        wrench=torch.randn(n, 6, generator=g),
        action=torch.randn(n, 3, generator=g),
        reward=torch.randn(n, generator=g),
        done=torch.rand(n, generator=g) > 0.5,
        phase=torch.randint(0, 2, (n,), generator=g),
        phase_names=("a", "b"),
        initial_pose=Pose(torch.randn(3, generator=g), q.clone()),
        goal_pose=Pose(torch.randn(3, generator=g), goal_q / goal_q.norm()),
        success=bool(seed % 2),
        task=task,
        extras={"grip": torch.randn(n, 2, generator=g), "count": torch.randint(0, 5, (n,), generator=g)},
    )


_FLOAT_FIELDS = ("joint_positions", "ee_position", "wrench", "action", "reward")


def _mutate(draw, d: Demonstration) -> bool:
    """Apply one drawn edit to ``d`` in place; return whether the result is a valid container."""
    n = len(d)
    kind = draw(
        st.sampled_from(
            [
                "float_value",
                "new_tensor",
                "done_flip",
                "success_flip",
                "task",
                "nonfinite",
                "quat_scale",
                "pose_quat",
                "phase_label",
                "timestamp_order",
                "rows",
                "done_type",
                "success_type",
                "extras_nan",
            ]
        )
    )
    t = draw(st.integers(0, n - 1))
    f = draw(st.sampled_from(_FLOAT_FIELDS))
    value = getattr(d, f)
    if kind == "float_value":
        value.view(n, -1)[t, 0] = draw(st.floats(width=32, allow_nan=False, allow_infinity=False))
        return True
    if kind == "new_tensor":
        setattr(d, f, torch.randn_like(value))
        return True
    if kind == "done_flip":
        d.done[t] = ~d.done[t]
        return True
    if kind == "success_flip":
        d.success = not d.success
        return True
    if kind == "task":
        d.task = draw(st.text(min_size=1, max_size=8))
        return True
    if kind == "nonfinite":
        value.view(n, -1)[t, 0] = draw(st.sampled_from([float("nan"), float("inf"), -float("inf")]))
        return False
    if kind == "quat_scale":
        d.ee_quaternion[t] *= draw(st.one_of(st.floats(0.0, 0.9), st.floats(1.1, 10.0)))
        return False
    if kind == "pose_quat":
        pose = draw(st.sampled_from([d.initial_pose, d.goal_pose]))
        pose.quaternion.mul_(draw(st.one_of(st.just(0.0), st.floats(1.1, 5.0))))
        return False
    if kind == "phase_label":
        d.phase[t] = draw(st.one_of(st.integers(-5, -1), st.integers(2, 9)))
        return False
    if kind == "timestamp_order":
        d.timestamps[t] = d.timestamps[t - 1] if t > 0 else d.timestamps[0] + 1.0
        return n < 2
    if kind == "rows":
        extra = draw(st.sampled_from([-1, 1, 5]))
        if n + extra < 1:
            extra = 1
        setattr(d, f, torch.zeros(n + extra, *value.shape[1:]))
        return False
    if kind == "done_type":
        d.done = draw(
            st.sampled_from([torch.full((n,), 0.5), torch.full((n,), 2), torch.zeros(n + 1).bool()])
        )
        return False
    if kind == "success_type":
        d.success = draw(st.sampled_from(["no", 2, 0.0, torch.tensor(0.3)]))
        return False
    d.extras["grip"][t, 1] = float("nan")  # extras_nan
    return False


@settings(max_examples=40)
@given(data=st.data())
def test_export_round_trips_or_raises_property(tmp_path_factory, data):
    """Any container that exports reads back with equal values; any invalid one raises and writes nothing."""
    lengths = data.draw(st.lists(st.integers(1, 6), min_size=1, max_size=3), label="lengths")
    demos = [
        _base_demo(n, seed=data.draw(st.integers(0, 2**16)), task=f"t{i}") for i, n in enumerate(lengths)
    ]
    ds = DemonstrationSet(demos, fps=20, robot_type="panda")
    victims = data.draw(st.sets(st.integers(0, len(ds) - 1), max_size=len(ds)), label="episodes edited")
    valid = all([_mutate(data.draw, ds[i]) for i in sorted(victims)])
    event("valid container" if valid else "invalid container")
    root = tmp_path_factory.mktemp("prop") / "ds"
    if valid:
        back = import_lerobot(export_lerobot(ds, root))
        assert back.equals(ds)
    else:
        with pytest.raises((ValueError, TypeError)):
            export_lerobot(ds, root)
        assert list(root.parent.iterdir()) == []
