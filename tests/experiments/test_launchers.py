"""The sweep through every launcher config: joblib (local), submitit (Slurm code path, local
executor) and Ray (a local cluster on 127.0.0.1, dashboard off); and resuming an interrupted sweep."""

from __future__ import annotations

import json

import pytest


def _results(out, name="default"):
    """``{"seed_0": results, ...}`` of a sweep (job dirs: <method>/seed_<s>/<other overrides>)."""
    files = sorted((out / name / "multirun").rglob("results.json"))
    return {next(p for p in f.parts if p.startswith("seed_")): json.loads(f.read_text()) for f in files}


def test_joblib_sweep_seeds_jobs_and_resumes(run_cli, tmp_path, tiny_replay):
    out = tmp_path / "out"
    proc = run_cli("-m", "launcher=joblib", "seed=0,1", *tiny_replay)
    res = _results(out)
    assert set(res) == {"seed_0", "seed_1"} and all(r["complete"] for r in res.values())
    # each job seeded itself: different demonstration sets per seed
    assert (
        res["seed_0"]["episodes"][0]["extras"]["initial_position"]
        != res["seed_1"]["episodes"][0]["extras"]["initial_position"]
    )
    assert res["seed_0"]["config"]["runtime"]["torch_threads"] == 1
    assert "| replay | retrieval | 2 |" in proc.stdout  # the table at the end of the sweep
    assert (out / "default" / "multirun" / "comparison.csv").exists()
    # interrupt: one job lost its results -> a rerun of the same sweep redoes only that one
    (r0,) = (out / "default" / "multirun" / "replay" / "seed_0").rglob("results.json")
    (r1,) = (out / "default" / "multirun" / "replay" / "seed_1").rglob("results.json")
    r1.unlink()
    m0 = r0.stat().st_mtime_ns
    run_cli("-m", "launcher=joblib", "seed=0,1", *tiny_replay)
    assert r1.exists() and r0.stat().st_mtime_ns == m0


def test_submitit_local_sweep(run_cli, tmp_path, tiny_replay):
    run_cli("-m", "launcher=submitit_local", "seed=0,1", *tiny_replay, timeout=600)
    res = _results(tmp_path / "out")
    assert set(res) == {"seed_0", "seed_1"} and all(r["complete"] for r in res.values())


@pytest.mark.slow
def test_ray_local_cluster_sweep(run_cli, tmp_path, tiny_replay):
    run_cli("-m", "launcher=ray_local", "seed=0,1", *tiny_replay, timeout=600)
    res = _results(tmp_path / "out")
    assert set(res) == {"seed_0", "seed_1"} and all(r["complete"] for r in res.values())
