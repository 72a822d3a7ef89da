"""Results schema (extensible) and the compare step."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from lfd_torch.eval.compare import (
    collect_episodes,
    compare_dir,
    episodes_to_success,
    learning_curves,
    summarize,
    summarize_training,
    to_markdown,
    training_runs,
)
from lfd_torch.eval.paper import PAPER_LENGTHS, paper_summary
from lfd_torch.eval.results import (
    REQUIRED_EPISODE_KEYS,
    EpisodeRecord,
    PartialEpisodes,
    RunResults,
    config_hash,
    load_results,
    provenance,
)


def _rec(method, cond, seed, ep, success, length=0.5, stage="eval", ret=1.0, **metrics):
    return EpisodeRecord(
        method,
        cond,
        seed,
        ep,
        success,
        "none" if success else "not_seated",
        length + 0.02,
        5.0,
        10.0,
        stage=stage,
        episode_return=ret,
        n_steps=500,
        metrics={"generated_path_length": length, **metrics},
    )


def _write_run(root, method, seed, recs, complete=True, **extra):
    res = RunResults(
        "exp",
        method,
        seed,
        {"seed": seed},
        "h",
        {"package_version": "0"},
        complete=complete,
        episodes=recs,
        extensions=extra,
    )
    return res.write(root / method / f"seed_{seed}" / "results.json")


def test_results_json_has_the_required_keys(tmp_path):
    p = _write_run(tmp_path, "two_phase", 0, [_rec("two_phase", "retrieval", 0, 0, True)])
    d = load_results(p)
    assert d["schema_version"] == 2 and d["complete"]
    e = d["episodes"][0]
    assert set(REQUIRED_EPISODE_KEYS) <= set(e) and "episode_return" not in e
    assert (e["stage"], e["return"], e["n_steps"], e["metrics"]) == (
        "eval",
        1.0,
        500,
        {"generated_path_length": 0.5},
    )
    assert EpisodeRecord.from_dict(e) == _rec("two_phase", "retrieval", 0, 0, True)
    assert not p.with_suffix(".json.tmp").exists()


def test_provenance_and_hash():
    prov = provenance()
    assert prov["package_version"] and "git_revision" in prov and prov["torch"]
    a = {"seed": 0, "runtime": {"torch_threads": 1}, "eval": {"progress": True, "n": 3}}
    b = {"seed": 0, "runtime": {"torch_threads": 4}, "eval": {"progress": False, "n": 3}}
    assert config_hash(a) == config_hash(b)
    assert config_hash(a) != config_hash({**a, "seed": 1})


def test_compare_means_and_spread_over_seeds(tmp_path):
    # seed 0: 2/2 successes, seed 1: 1/2 -> mean 75 %, sd 35.4 %
    _write_run(tmp_path, "two_phase", 0, [_rec("two_phase", "retrieval", 0, i, True, 0.4) for i in range(2)])
    _write_run(
        tmp_path,
        "two_phase",
        1,
        [_rec("two_phase", "retrieval", 1, 0, True, 0.6), _rec("two_phase", "retrieval", 1, 1, False, 0.6)],
    )
    md, rows = compare_dir(tmp_path)
    (r,) = rows
    assert (r.n_seeds, r.n_episodes, r.n_success) == (2, 4, 3)
    assert r.success_mean == pytest.approx(0.75) and r.success_std == pytest.approx(0.3536, abs=1e-3)
    assert r.metrics["generated_path_length"] == pytest.approx((0.5, 0.1414), abs=1e-3)
    assert r.failures == {"not_seated": 1}
    assert "75.0% ± 35.4 (3/4)" in md and "9/9 (100%)" in md  # paper's Table 1 beside ours
    rows_csv = list(csv.DictReader((tmp_path / "comparison.csv").open()))
    assert float(rows_csv[0]["success_mean"]) == pytest.approx(0.75)
    assert (tmp_path / "comparison.md").read_text().startswith("| method |")


def test_compare_aggregates_metrics_of_later_methods(tmp_path):
    recs = [_rec("corrections", "retrieval", 0, i, True, corrections_used=c) for i, c in enumerate((3, 5))]
    recs.append(_rec("corrections", "retrieval", 0, 2, True, model_error=float("nan")))  # NaN = undefined
    p = _write_run(tmp_path, "corrections", 0, recs, losses={"critic": [[0, 1.0], [1, 2.0]]})
    d = json.loads(p.read_text())
    d["episodes"][0]["a_new_top_level_key"] = 4  # unknown keys are ignored
    p.write_text(json.dumps(d))
    _write_run(tmp_path, "two_phase", 0, [_rec("two_phase", "retrieval", 0, 0, False)])
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "results.json").write_text("{}")  # not ours: ignored
    eps, runs = collect_episodes(tmp_path)
    assert len(eps) == 4 and len(runs) == 2
    rows = summarize(eps)
    assert [r.method for r in rows] == ["two_phase", "corrections"]  # project methods first
    corr = rows[1]
    assert corr.metrics["corrections_used"] == (4.0, 0.0)  # mean over its 2 episodes, 1 seed
    assert corr.metrics["return"] == (1.0, 0.0) and corr.metrics["n_steps"] == (500.0, 0.0)
    assert np.isnan(corr.metrics["model_error"][0])
    md = to_markdown(rows)
    assert "| corrections_used |" in md.splitlines()[0]
    assert "model_error" not in md  # no finite value anywhere: no column
    compare_dir(tmp_path)
    cols = next(csv.reader((tmp_path / "comparison.csv").open()))
    assert "corrections_used_mean" in cols and "generated_path_length_std" in cols


def test_compare_reads_schema_1_files_beside_schema_2(tmp_path):
    """A results.json written before issue 11 (schema 1: generated_path_length at the top level)."""
    old = {
        "schema_version": 1,
        "complete": True,
        "method": "two_phase",
        "seed": 1,
        "episodes": [
            {
                "method": "two_phase",
                "condition": "retrieval",
                "seed": 1,
                "episode": 0,
                "success": True,
                "failure_reason": "none",
                "generated_path_length": 0.6,
                "executed_path_length": 0.62,
                "duration_s": 5.0,
                "peak_force": 10.0,
                "extras": {"n_steps": 500},
            }
        ],
    }
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "results.json").write_text(json.dumps(old))
    _write_run(tmp_path, "two_phase", 0, [_rec("two_phase", "retrieval", 0, 0, True, 0.4)])
    rec = EpisodeRecord.from_dict(old["episodes"][0])
    assert rec.stage == "eval" and rec.n_steps == 500 and np.isnan(rec.episode_return)
    assert rec.metrics == {"generated_path_length": 0.6}
    md, (row,) = compare_dir(tmp_path)
    assert (row.n_seeds, row.n_success) == (2, 2)
    assert row.metrics["generated_path_length"] == pytest.approx((0.5, 0.1414), abs=1e-3)
    assert row.metrics["return"] == (1.0, 0.0)  # the schema-1 seed has no return: skipped


def test_episodes_to_success_and_learning_curves(tmp_path):
    # seed 0 succeeds from its 4th training episode on, seed 1 from its 6th, seed 2 never
    outcomes = {0: [0, 0, 0, 1, 1, 1, 1, 1], 1: [0, 0, 0, 0, 0, 1, 1, 1, 1, 1], 2: [0, 1, 0, 1]}
    for seed, ok in outcomes.items():
        recs = [_rec("sac", "train", seed, i, bool(v), stage="train", ret=float(i)) for i, v in enumerate(ok)]
        recs.append(_rec("sac", "peg", seed, 0, True))  # an evaluation episode after training
        _write_run(tmp_path, "sac", seed, recs)
    eps, _ = collect_episodes(tmp_path)
    runs = training_runs(eps)
    assert sorted(runs["sac"]) == [0, 1, 2] and [e["episode"] for e in runs["sac"][1]] == list(range(10))
    assert episodes_to_success(runs["sac"][0], window=3, threshold=1.0) == 6
    assert episodes_to_success(runs["sac"][1], window=3, threshold=1.0) == 8
    assert episodes_to_success(runs["sac"][2], window=3, threshold=1.0) is None
    assert episodes_to_success(runs["sac"][2], window=2, threshold=0.5) == 2
    with pytest.raises(ValueError, match="window"):
        episodes_to_success(runs["sac"][0], window=0)
    x, curves = learning_curves(eps, "return")["sac"]
    assert x == list(range(1, 11)) and curves[0][:3] == [0.0, 1.0, 2.0] and np.isnan(curves[0][9])
    _, succ = learning_curves(eps, "success", window=2)["sac"]
    assert succ[0][:5] == [0.0, 0.0, 0.0, 0.5, 1.0]
    (row,) = summarize_training(eps, window=3, threshold=1.0)
    assert (row.n_seeds, row.n_episodes, row.to_success) == (3, (4, 10), [6, 8])
    assert row.to_success_mean_std == pytest.approx((7.0, 1.4142), abs=1e-3)
    (ev,) = summarize(eps)  # the table has the evaluation records only
    assert (ev.condition, ev.n_episodes) == ("peg", 3)
    md, _ = compare_dir(tmp_path, window=3, threshold=1.0)
    assert "| sac | 3 | 4-10 | 7.0 ± 1.4 | 2/3 |" in md
    assert (tmp_path / "learning_curves.png").stat().st_size > 10_000


def test_incomplete_runs_are_flagged(tmp_path):
    _write_run(tmp_path, "tpgmm_k8", 0, [_rec("tpgmm_k8", "novel_initial", 0, 0, True)], complete=False)
    md, rows = compare_dir(tmp_path)
    assert rows[0].incomplete_runs == 1 and "(1 incomplete)" in md


def test_partial_log_keeps_only_the_same_config(tmp_path):
    log = PartialEpisodes(tmp_path / "p.jsonl", "A")
    log.append(_rec("m", "retrieval", 0, 0, True))
    PartialEpisodes(tmp_path / "p.jsonl", "B").append(_rec("m", "retrieval", 0, 1, True))
    with (tmp_path / "p.jsonl").open("a") as f:
        f.write('{"config_hash": "A", "rec')  # a line cut by a kill
    assert list(log.load()) == [("eval", "retrieval", 0)]


def test_paper_numbers():
    assert len(PAPER_LENGTHS[("two_phase", "retrieval")]) == 9
    assert paper_summary("tpgmm_k8", "retrieval")["paper_success"] == "4/9 (44%)"
    assert paper_summary("tpgmm_bic", "retrieval")["paper_success"] == "-"
    assert paper_summary("two_phase", "novel_initial")["paper_length"].startswith("0.874")


def test_compare_script(tmp_path, capsys):
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "experiments" / "compare.py"
    main = runpy.run_path(str(script))["main"]
    assert main([str(tmp_path)]) == 1  # nothing to aggregate
    _write_run(tmp_path, "tpgmm_k13", 0, [_rec("tpgmm_k13", "retrieval", 0, 0, True)])
    assert main([str(tmp_path), "--out", str(tmp_path / "report")]) == 0
    assert "| tpgmm_k13 | retrieval | 1 | 1 | 100.0% (1/1)" in capsys.readouterr().out
    assert (tmp_path / "report" / "comparison.csv").exists()
