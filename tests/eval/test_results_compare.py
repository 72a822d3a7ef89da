"""Results schema (extensible) and the compare step."""

from __future__ import annotations

import csv
import json

import pytest

from lfd_torch.eval.compare import collect_episodes, compare_dir, summarize, to_markdown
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


def _rec(method, cond, seed, ep, success, length=0.5, **extras):
    return EpisodeRecord(
        method,
        cond,
        seed,
        ep,
        success,
        "none" if success else "not_seated",
        length,
        length + 0.02,
        5.0,
        10.0,
        extras,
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
    assert d["schema_version"] == 1 and d["complete"]
    assert set(REQUIRED_EPISODE_KEYS) <= set(d["episodes"][0])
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


def test_later_methods_extend_the_schema_without_breaking_compare(tmp_path):
    recs = [_rec("corrections", "retrieval", 0, 0, True, corrections_used=3)]
    p = _write_run(tmp_path, "corrections", 0, recs, learning_curves={"return": [[0, 1.0], [1, 2.0]]})
    d = json.loads(p.read_text())
    d["episodes"][0]["episodes_to_success"] = 4  # a new top-level episode key
    d["schema_version"] = 2
    p.write_text(json.dumps(d))
    _write_run(tmp_path, "two_phase", 0, [_rec("two_phase", "retrieval", 0, 0, False)])
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "results.json").write_text("{}")  # not ours: ignored
    eps, runs = collect_episodes(tmp_path)
    assert len(eps) == 2 and len(runs) == 2
    rows = summarize(eps)
    assert [r.method for r in rows] == ["two_phase", "corrections"]  # project methods first
    assert "corrections" in to_markdown(rows)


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
    assert list(log.load()) == [("retrieval", 0)]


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
