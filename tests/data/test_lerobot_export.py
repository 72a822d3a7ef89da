"""Export through lerobot: lossless round trip, LeRobotDataset reads it, exact stats, atomicity."""

from __future__ import annotations

import json
import os
from pathlib import Path

import hypothesis.strategies as st
import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from hypothesis import given, settings

from lfd_torch.data import DemonstrationSet, export_lerobot, import_lerobot, synthetic_set
from lfd_torch.data.stats import QUANTILES

from .conftest import make_demo


def test_round_trip_is_bit_identical(demo_set, exported_root):
    back = DemonstrationSet.from_lerobot(exported_root)
    assert back.equals(demo_set)
    assert back[0].extras["contact_count"].dtype == torch.int64
    assert [d.task for d in back] == [d.task for d in demo_set]
    assert back.fps == 50 and back.robot_type == "panda"


def test_layout_and_sidecar(exported_root):
    info = json.loads((exported_root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 4
    feats = info["features"]
    assert (
        feats["observation.state"]["shape"] == [7] and feats["observation.ee_quaternion"]["names"][0] == "qw"
    )
    assert feats["next.done"]["dtype"] == "bool" and feats["phase"]["dtype"] == "int64"
    assert feats["episode.switch_pose"]["shape"] == [7]
    meta = json.loads((exported_root / "meta/lfd_torch.json").read_text())
    assert meta["phase_names"] == ["approaching", "assembling"]
    assert not [p for p in exported_root.parent.iterdir() if p.name.startswith(".")], "temp dir left behind"


@pytest.fixture(scope="module")
def lerobot_ds(exported_root):
    assert os.environ.get("HF_HUB_OFFLINE") == "1"
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/peg", root=exported_root)


def test_lerobot_reads_frame_values(demo_set, lerobot_ds):
    assert lerobot_ds.num_episodes == len(demo_set) and lerobot_ds.num_frames == demo_set.num_frames
    offsets = np.concatenate([[0], np.cumsum(demo_set.lengths.numpy())])
    for e, d in enumerate(demo_set):
        for t in (0, len(d) // 2, len(d) - 1):
            item = lerobot_ds[int(offsets[e]) + t]
            assert int(item["episode_index"]) == e and int(item["frame_index"]) == t
            assert torch.equal(item["observation.state"], d.joint_positions[t])
            assert torch.equal(item["observation.ee_quaternion"], d.ee_quaternion[t])
            assert torch.equal(item["observation.wrench"], d.wrench[t])
            assert torch.equal(item["action"], d.action[t])
            assert float(item["next.reward"]) == float(d.reward[t])
            assert bool(item["next.done"]) == bool(d.done[t])
            assert int(item["phase"]) == int(d.phase[t])
            assert float(item["timestamp"]) == float(d.timestamps[t])
            assert torch.equal(item["episode.goal_pose"], d.goal_pose.to_vector())
            assert torch.equal(item["observation.gripper"], d.extras["observation.gripper"][t])
            assert item["task"] == d.task


def test_lerobot_episode_boundaries(demo_set, lerobot_ds):
    offsets = np.concatenate([[0], np.cumsum(demo_set.lengths.numpy())])
    for e in range(len(demo_set)):
        ep = lerobot_ds.meta.episodes[e]
        assert ep["dataset_from_index"] == offsets[e] and ep["dataset_to_index"] == offsets[e + 1]
        assert ep["length"] == len(demo_set[e]) and ep["tasks"] == [demo_set[e].task]


def test_lerobot_delta_timestamps_windows(demo_set, exported_root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dt = 1 / demo_set.fps
    ds = LeRobotDataset("local/peg", root=exported_root, delta_timestamps={"action": [-dt, 0.0, dt, 2 * dt]})
    n0 = len(demo_set[0])
    first, last = ds[0], ds[n0 - 1]
    a0 = demo_set[0].action
    assert first["action"].shape == (4, a0.shape[1])
    assert first["action_is_pad"].tolist() == [True, False, False, False]
    assert torch.equal(first["action"][1:], a0[:3])
    assert last["action_is_pad"].tolist() == [False, False, True, True]
    assert torch.equal(last["action"][:2], a0[-2:])
    # the window never crosses into the next episode
    nxt = ds[n0]
    assert torch.equal(nxt["action"][1], demo_set[1].action[0]) and nxt["action_is_pad"][0]


def test_stats_are_exact(demo_set, exported_root, lerobot_ds):
    stats = json.loads((exported_root / "meta/stats.json").read_text())
    wrench = demo_set.stack("wrench").double().numpy()
    s = stats["observation.wrench"]
    np.testing.assert_allclose(s["mean"], wrench.mean(0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["std"], wrench.std(0), rtol=0, atol=1e-12)
    for key, q in QUANTILES.items():
        np.testing.assert_allclose(s[key], np.quantile(wrench, q, axis=0), rtol=0, atol=1e-12)
    assert s["count"] == [demo_set.num_frames]
    phase = demo_set.stack("phase").numpy()
    assert stats["phase"]["q50"] == [float(np.quantile(phase, 0.5))]
    assert stats["next.done"]["q01"] == [0.0]  # lerobot's histogram gives -1e-10 here
    ts = demo_set.stack("timestamps").double().numpy()
    np.testing.assert_allclose(stats["timestamp"]["q90"], [np.quantile(ts, 0.9)])
    expected_keys = set(json.loads((exported_root / "meta/info.json").read_text())["features"])
    assert set(stats) == expected_keys
    # lerobot loads them
    np.testing.assert_allclose(lerobot_ds.meta.stats["observation.wrench"]["q50"], s["q50"])


def test_per_episode_stats_are_exact(demo_set, exported_root):
    table = pq.read_table(next((exported_root / "meta/episodes").glob("chunk-*/file-*.parquet")))
    rows = table.to_pylist()
    for e, d in enumerate(demo_set):
        ee = d.ee_position.double().numpy()
        np.testing.assert_allclose(rows[e]["stats/observation.ee_position/q10"], np.quantile(ee, 0.1, axis=0))
        np.testing.assert_allclose(rows[e]["stats/observation.ee_position/std"], ee.std(0))


def test_quantile_merge_is_fixed(tmp_path):
    """Episodes of 30 frames over [0, 1] and 70 over [10, 11]: the median lies in [10, 11]; lerobot 0.4.4
    averages the per-episode medians weighted by length (issue #4156) and gets ~7.5, where no data lies."""
    from lerobot.datasets.compute_stats import aggregate_stats, get_feature_stats

    demos = []
    for n, lo in ((30, 0.0), (70, 10.0)):
        pos = torch.zeros(n, 3)
        pos[:, 0] = torch.linspace(lo, lo + 1, n)
        demos.append(make_demo(n, ee_position=pos, timestamps=torch.arange(n) / 10))
    root = export_lerobot(DemonstrationSet(demos, fps=10), tmp_path / "two")
    stats = json.loads((root / "meta/stats.json").read_text())["observation.ee_position"]
    x = torch.cat([d.ee_position[:, 0] for d in demos]).double().numpy()
    for key, q in QUANTILES.items():
        assert stats[key][0] == pytest.approx(np.quantile(x, q), abs=1e-12)
    assert 10.0 <= stats["q50"][0] <= 11.0
    per_episode = [{"x": get_feature_stats(d.ee_position.numpy(), axis=0, keepdims=False)} for d in demos]
    lerobot_q50 = aggregate_stats(per_episode)["x"]["q50"][0]
    assert 7.0 < lerobot_q50 < 8.0


def test_crash_mid_episode_leaves_nothing(tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = synthetic_set(3, 20, fps=100)
    calls = {"add": 0, "finalize": 0}
    add, fin = LeRobotDataset.add_frame, LeRobotDataset.finalize

    def flaky_add(self, frame):
        calls["add"] += 1
        if calls["add"] == 30:  # in the middle of the second episode
            raise RuntimeError("simulated crash")
        return add(self, frame)

    def counting_finalize(self):
        calls["finalize"] += 1
        return fin(self)

    monkeypatch.setattr(LeRobotDataset, "add_frame", flaky_add)
    monkeypatch.setattr(LeRobotDataset, "finalize", counting_finalize)
    dest = tmp_path / "out"
    with pytest.raises(RuntimeError, match="simulated crash"):
        ds.to_lerobot(dest)
    assert not dest.exists() and list(tmp_path.iterdir()) == []
    assert calls["finalize"] == 1


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_crash_keeps_previous_content(tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dest = tmp_path / "out"
    first = synthetic_set(2, 15, fps=100, seed=1)
    first.to_lerobot(dest)
    before = _snapshot(dest)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        first.to_lerobot(dest)

    def boom(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(LeRobotDataset, "save_episode", boom)
    with pytest.raises(KeyboardInterrupt):
        synthetic_set(2, 15, fps=100, seed=2).to_lerobot(dest, overwrite=True)
    assert _snapshot(dest) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    monkeypatch.undo()
    second = synthetic_set(2, 15, fps=100, seed=2)
    second.to_lerobot(dest, overwrite=True)
    assert import_lerobot(dest).equals(second)


def test_export_refusals(tmp_path):
    ds = synthetic_set(1, 10)
    (tmp_path / "notadataset").mkdir()
    with pytest.raises(FileExistsError, match="not a LeRobot dataset"):
        ds.to_lerobot(tmp_path / "notadataset", overwrite=True)
    with pytest.raises(ValueError, match="empty"):
        DemonstrationSet([], fps=10).to_lerobot(tmp_path / "e")
    with pytest.raises(ValueError, match="expected 1/fps"):
        DemonstrationSet(list(ds), fps=30).to_lerobot(tmp_path / "t")
    bad = ds[0].replace(extras={"action": torch.zeros(10)})
    with pytest.raises(ValueError, match="reserved"):
        DemonstrationSet([bad], fps=ds.fps).to_lerobot(tmp_path / "r")


def test_embed_images_is_restored(tmp_path):
    from lerobot.datasets import lerobot_dataset, utils

    synthetic_set(1, 8).to_lerobot(tmp_path / "x")
    assert lerobot_dataset.embed_images is utils.embed_images


def test_skipping_embed_images_writes_the_same_data(tmp_path, monkeypatch):
    from lerobot.datasets import utils

    from lfd_torch.data import lerobot_export

    ds = synthetic_set(2, 9, seed=7)
    fast = export_lerobot(ds, tmp_path / "fast")
    monkeypatch.setattr(lerobot_export, "_identity", utils.embed_images)  # lerobot's own path
    slow = export_lerobot(ds, tmp_path / "slow")
    for rel in ("data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet"):
        assert pq.read_table(fast / rel).equals(pq.read_table(slow / rel))


def test_float64_is_rounded_to_float32(tmp_path):
    ds = synthetic_set(2, 12, dtype=torch.float64)
    back = import_lerobot(export_lerobot(ds, tmp_path / "f64"))
    assert back[0].ee_position.dtype == torch.float32
    assert torch.equal(back[0].ee_position, ds[0].ee_position.float())
    assert torch.equal(back[1].timestamps, ds[1].timestamps.float())


field_flags = st.fixed_dictionaries(
    {f: st.booleans() for f in ("joint_positions", "wrench", "action", "reward", "done", "phase", "success")}
)


@settings(max_examples=8)
@given(
    lengths=st.lists(st.integers(1, 6), min_size=1, max_size=3),
    flags=field_flags,
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(tmp_path_factory, lengths, flags, seed):
    g = torch.Generator().manual_seed(seed)
    demos = []
    for i, n in enumerate(lengths):
        kw: dict = {"timestamps": torch.arange(n, dtype=torch.float32) / 25, "task": f"task {i % 2}"}
        kw["ee_position"] = torch.randn(n, 3, generator=g) * 1e3
        if flags["joint_positions"]:
            kw["joint_positions"] = torch.randn(n, 7, generator=g)
        if flags["wrench"]:
            kw["wrench"] = torch.randn(n, 6, generator=g).mul(1e-20)  # tiny values survive too
        if flags["action"]:
            kw["action"] = torch.randn(n, 2, generator=g)
        if flags["reward"]:
            kw["reward"] = torch.randn(n, generator=g)
        if flags["done"]:
            kw["done"] = torch.rand(n, generator=g) > 0.5
        if flags["phase"]:
            kw["phase"] = torch.randint(0, 3, (n,), generator=g)
            kw["phase_names"] = ("a", "b", "c")
        if flags["success"]:
            kw["success"] = bool(i % 2)
        demos.append(make_demo(**kw, n=n))
    ds = DemonstrationSet(demos, fps=25, robot_type=None)
    root = tmp_path_factory.mktemp("prop") / "ds"
    back = import_lerobot(export_lerobot(ds, root))
    assert back.equals(ds)


def test_extras_of_any_shape(tmp_path):
    g = torch.Generator().manual_seed(0)
    base = synthetic_set(2, 6)
    demos = []
    for d in base:
        extras = {
            "col": torch.rand(6, 1, generator=g),
            "grid": torch.rand(6, 2, 3, generator=g),
            "flag": d.done,
        }
        demos.append(d.replace(extras=extras))
    ds = DemonstrationSet(demos, fps=base.fps)
    back = import_lerobot(export_lerobot(ds, tmp_path / "x"))
    for a, b in zip(ds, back, strict=True):
        assert torch.equal(b.extras["grid"], a.extras["grid"])
        assert torch.equal(b.extras["flag"], a.extras["flag"])
        assert torch.equal(b.extras["col"], a.extras["col"][:, 0])  # LeRobot stores (1,) features as scalars
    stats = json.loads((tmp_path / "x/meta/stats.json").read_text())["grid"]
    grid = torch.cat([d.extras["grid"] for d in ds]).double().numpy()
    np.testing.assert_allclose(stats["q90"], np.quantile(grid, 0.9, axis=0))
