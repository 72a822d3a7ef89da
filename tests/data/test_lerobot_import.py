"""Import of LeRobot v3.0 datasets: a dataset written by lerobot itself, mappings, and every bad input."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import torch

from lfd_torch.data import DemonstrationSet, LeRobotFormatError, import_lerobot, inspect_lerobot

from .conftest import NATIVE_FPS, NATIVE_LENGTHS, NATIVE_TASKS, native_values


def _import(root, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return import_lerobot(root, **kw)


def test_native_dataset_default_mapping(native_root):
    with pytest.warns(UserWarning, match=r"skipped non-tabular features \['observation.images.cam'\]"):
        ds = import_lerobot(native_root)
    assert len(ds) == 3 and ds.fps == NATIVE_FPS and ds.lengths.tolist() == list(NATIVE_LENGTHS)
    for e, d in enumerate(ds):
        assert d.task == NATIVE_TASKS[e]
        assert torch.equal(d.timestamps, torch.arange(len(d), dtype=torch.float32) / NATIVE_FPS)
        for t in range(len(d)):
            v = native_values(e, t)
            assert torch.equal(d.joint_positions[t], torch.from_numpy(v["observation.state"]))
            assert torch.equal(d.action[t], torch.from_numpy(v["action"]))
            assert float(d.reward[t]) == float(v["next.reward"][0])
            assert bool(d.done[t]) == bool(v["next.done"][0])
            assert torch.equal(d.extras["observation.pose"][t], torch.from_numpy(v["observation.pose"]))
        assert d.ee_position is None and d.initial_pose is None and d.success is None


def test_native_dataset_mapping_and_derived_frames(native_root):
    mapping = {"observation.pose": "ee_pose", "observation.state[0:4]": "joint_positions", "action": "action"}
    ds = _import(native_root, features=mapping)
    d = ds[1]
    pose = np.stack([native_values(1, t)["observation.pose"] for t in range(len(d))])
    assert torch.equal(d.ee_position, torch.from_numpy(pose[:, :3]))
    # quaternions come back as the same rotations, sign-aligned along the episode
    q = torch.from_numpy(pose[:, 3:])
    assert torch.equal(d.ee_quaternion.abs(), q.abs())
    assert bool(((d.ee_quaternion[1:] * d.ee_quaternion[:-1]).sum(-1) >= 0).all())
    assert d.joint_positions.shape == (len(d), 4) and d.reward is None and not d.extras
    assert torch.equal(d.initial_pose.position, d.ee_position[0]) and torch.equal(
        d.goal_pose.position, d.ee_position[-1]
    )
    assert torch.equal(d.goal_pose.quaternion, d.ee_quaternion[-1]) and d.switch_pose is None
    no_frames = _import(native_root, features=mapping, derive_frames=False)
    assert no_frames[0].initial_pose is None


def test_mapping_as_hydra_config(native_root):
    from omegaconf import OmegaConf

    cfg = OmegaConf.create({"observation.state[3:]": "extras.tail", "next.done": "done", "next.reward": None})
    ds = _import(native_root, features=cfg)
    assert (
        ds[0].extras["tail"].shape == (NATIVE_LENGTHS[0], 3)
        and ds[0].done is not None
        and ds[0].reward is None
    )


def test_episode_selection(native_root):
    ds = _import(native_root, episodes=[2, 0])
    assert ds.lengths.tolist() == [NATIVE_LENGTHS[2], NATIVE_LENGTHS[0]]
    assert torch.equal(ds[0].action[0], torch.from_numpy(native_values(2, 0)["action"]))
    with pytest.raises(LeRobotFormatError, match="episode 7 not in the episode metadata"):
        _import(native_root, episodes=[7])


def test_derived_switch_pose_from_phase(demo_set, tmp_path):
    stripped = DemonstrationSet(
        [d.replace(initial_pose=None, goal_pose=None, switch_pose=None) for d in demo_set], fps=demo_set.fps
    )
    root = stripped.to_lerobot(tmp_path / "noframes")
    assert _import(root)[0].switch_pose is None  # ours: no deriving by default, the round trip stays exact
    back = _import(root, derive_frames=True)
    for d, orig in zip(back, demo_set, strict=True):
        k = int(torch.nonzero(d.phase)[0])
        assert d.switch_pose.equals(orig.switch_pose) and torch.equal(
            d.switch_pose.position, d.ee_position[k]
        )
        assert torch.equal(d.initial_pose.quaternion, d.ee_quaternion[0])


def test_inspect(native_root, exported_root):
    s = inspect_lerobot(native_root)
    assert s["total_episodes"] == 3 and [e["length"] for e in s["episodes"]] == list(NATIVE_LENGTHS)
    assert s["tasks"] == ["pick the cube", "place the cube"] and "observation.state" in s["stats"]
    assert s["lfd_torch"] is None and inspect_lerobot(exported_root)["lfd_torch"]["version"] == 1


# ----------------------------------------------------------------------------- bad inputs
@pytest.fixture
def copy_root(native_root, tmp_path):
    dest = tmp_path / "copy"
    shutil.copytree(native_root, dest)
    return dest


def _data_file(root):
    return next((root / "data").glob("chunk-*/file-*.parquet"))


def _edit_info(root, fn):
    path = root / "meta/info.json"
    info = json.loads(path.read_text())
    fn(info)
    path.write_text(json.dumps(info))


def test_error_missing_info(copy_root):
    (copy_root / "meta/info.json").unlink()
    with pytest.raises(LeRobotFormatError, match=r"meta/info.json: missing"):
        import_lerobot(copy_root)


def test_error_not_a_directory(tmp_path):
    with pytest.raises(LeRobotFormatError, match="no such dataset directory"):
        import_lerobot(tmp_path / "nothing")


def test_error_v21(copy_root):
    _edit_info(copy_root, lambda info: info.update(codebase_version="v2.1"))
    with pytest.raises(
        LeRobotFormatError, match=r"LeRobot v2.1 dataset.*convert_dataset_v21_to_v30 --repo-id"
    ):
        import_lerobot(copy_root)
    (copy_root / "meta/info.json").unlink()
    (copy_root / "meta/episodes.jsonl").write_text("{}\n")
    with pytest.raises(LeRobotFormatError, match="v2.x layout.*convert_dataset_v21_to_v30"):
        import_lerobot(copy_root)


def test_error_truncated_parquet(copy_root):
    path = _data_file(copy_root)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LeRobotFormatError, match=rf"{path.name}: not a readable parquet data file"):
        _import(copy_root)


def test_error_unfinalized_dataset(copy_root):
    shutil.rmtree(copy_root / "meta/episodes")
    with pytest.raises(LeRobotFormatError, match="no episode metadata files"):
        _import(copy_root)


def test_error_feature_not_declared(copy_root):
    with pytest.raises(
        LeRobotFormatError, match=r"info.json: feature 'observation.wrench' .* not in this dataset"
    ):
        import_lerobot(copy_root, features={"observation.wrench": "wrench"})


def test_error_feature_missing_from_parquet(copy_root):
    path = _data_file(copy_root)
    pq.write_table(pq.read_table(path).drop_columns(["action"]), path)
    with pytest.raises(LeRobotFormatError, match=rf"{path.name}: feature\(s\) \['action'\] missing"):
        _import(copy_root)


def test_error_nan(copy_root):
    path = _data_file(copy_root)
    table = pq.read_table(path)
    i = table.column_names.index("action")
    values = np.stack(table.column("action").to_numpy(zero_copy_only=False))
    values[NATIVE_LENGTHS[0] + 2, 1] = np.nan
    col = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel(), pa.float32()), 6)
    pq.write_table(table.set_column(i, "action", col), path)
    with pytest.raises(LeRobotFormatError, match=rf"{path.name}: feature 'action' contains NaN .*episode 1"):
        _import(copy_root)


def test_error_shape_mismatch_with_info(copy_root):
    _edit_info(copy_root, lambda info: info["features"]["action"].update(shape=[5]))
    with pytest.raises(
        LeRobotFormatError,
        match=r"file-000.parquet: feature 'action' has per-frame shape \(6,\) "
        r"but meta/info.json declares \(5,\)",
    ):
        _import(copy_root)


def test_error_shape_mismatch_with_field(native_root):
    with pytest.raises(
        LeRobotFormatError,
        match=r"'observation.state' has per-frame shape \(6,\) but field "
        r"'ee_position' needs \(3,\)",
    ):
        import_lerobot(native_root, features={"observation.state": "ee_position"})
    with pytest.raises(LeRobotFormatError, match=r"'action' .* field 'reward' needs \(1,\)"):
        import_lerobot(native_root, features={"action": "reward"})


def test_error_bad_mapping(native_root):
    with pytest.raises(ValueError, match="unknown field 'joints'"):
        import_lerobot(native_root, features={"observation.state": "joints"})
    with pytest.raises(ValueError, match="mapped twice"):
        import_lerobot(native_root, features={"observation.state": "action", "action": "action"})
    with pytest.raises(LeRobotFormatError, match="only tabular features"):
        import_lerobot(native_root, features={"observation.images.cam": "extras"})


def test_video_features_are_skipped_with_a_message(copy_root):
    _edit_info(
        copy_root,
        lambda info: info["features"].update(
            {"observation.images.wrist": {"dtype": "video", "shape": [64, 64, 3], "names": None}}
        ),
    )
    with pytest.warns(UserWarning, match=r"observation.images.wrist.*video decoder"):
        ds = import_lerobot(copy_root)
    assert "observation.images.wrist" not in ds[0].extras


def test_error_inconsistent_episode_metadata(copy_root):
    path = next((copy_root / "meta/episodes").glob("chunk-*/file-*.parquet"))
    table = pq.read_table(path)
    i = table.column_names.index("dataset_to_index")
    table = table.set_column(i, "dataset_to_index", pc.subtract(table.column(i), 1))
    pq.write_table(table, path)
    with pytest.raises(LeRobotFormatError, match="episode 0 has more frames than meta/episodes records"):
        _import(copy_root)


def test_without_sidecar_phase_names_are_set_wide(exported_root, demo_set, tmp_path):
    root = tmp_path / "nosidecar"
    shutil.copytree(exported_root, root)
    (root / "meta/lfd_torch.json").unlink()
    first = demo_set[0]
    only_zero = np.flatnonzero(first.phase.numpy() == 0)
    path = _data_file(root)
    table = pq.read_table(path)
    i = table.column_names.index("phase")
    phase = table.column("phase").to_numpy().copy()
    phase[: len(first)] = 0  # episode 0 now has a single label; the set still needs one name list
    pq.write_table(table.set_column(i, "phase", pa.array(phase)), path)
    ds = import_lerobot(root)
    assert all(d.phase_names == ("phase_0", "phase_1") for d in ds) and len(only_zero) > 0
    assert ds[1].switch_pose.equals(demo_set[1].switch_pose)  # stored frames are kept, not re-derived


def test_dataset_spread_over_several_files(tmp_path):
    """lerobot starts a new data file when one grows past data_files_size_in_mb; import reads them all."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "multi"
    features = {"observation.state": {"dtype": "float32", "shape": (3,), "names": None}}
    ds = LeRobotDataset.create("local/multi", fps=10, features=features, root=root, use_videos=False)
    ds.meta.update_chunk_settings(data_files_size_in_mb=1e-6)  # every episode in its own file
    rng = np.random.default_rng(0)
    states = [rng.normal(size=(n, 3)).astype(np.float32) for n in (4, 6, 5)]
    try:
        for e, x in enumerate(states):
            for row in x:
                ds.add_frame({"observation.state": row, "task": f"t{e}"})
            ds.save_episode()
    finally:
        ds.finalize()
    assert len(list((root / "data").rglob("*.parquet"))) == 3
    back = _import(root)
    assert [d.task for d in back] == ["t0", "t1", "t2"]
    for d, x in zip(back, states, strict=True):
        assert torch.equal(d.joint_positions, torch.from_numpy(x))
    # a subset reads only its own files: losing another episode's file does not matter to it
    sorted((root / "data").rglob("*.parquet"))[2].unlink()
    sub = _import(root, episodes=[1, 0])
    assert torch.equal(sub[0].joint_positions, torch.from_numpy(states[1]))
    with pytest.raises(LeRobotFormatError, match=r"episode 2: meta/episodes says rows \[10, 15\)"):
        _import(root)


@pytest.mark.parametrize(
    "spec, problem",
    [
        ("[5:20]", r"stop 20 is past its width 6"),
        ("[:7]", r"stop 7 is past its width 6"),
        ("[-8:]", r"start -8 is before its first column \(width 6\)"),
        ("[7:]", r"start 7 is past its width 6"),
        ("[4:2]", r"is empty"),
    ],
)
def test_error_slice_wider_than_feature(native_root, spec, problem):
    """A mapping slice is taken as written or refused, never clipped (issue 9 item 4)."""
    with pytest.raises(
        LeRobotFormatError,
        match=rf"slice 'observation.state\{spec[:-1]}\]' of feature 'observation.state'.*{problem}",
    ):
        _import(native_root, features={f"observation.state{spec}": "joint_positions"})


def test_slices_within_the_feature(native_root):
    ds = _import(native_root, features={"observation.state[-2:]": "joint_positions", "action[0:6]": "action"})
    assert ds[0].joint_positions.shape[1] == 2 and ds[0].action.shape[1] == 6
