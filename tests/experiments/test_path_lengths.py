"""experiments/path_lengths.py: lengths per method and condition, ratios to two_phase, the paper's beside."""

from __future__ import annotations

import csv
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _write(root: Path, method: str, lengths: list[tuple[float, float, bool]]) -> None:
    from lfd_torch.eval.results import EpisodeRecord, RunResults

    run = RunResults("t", method, 0, {}, "x", {}, complete=True)
    for i, (gen, exe, ok) in enumerate(lengths):
        run.episodes.append(
            EpisodeRecord(
                method,
                "novel_initial",
                0,
                i,
                ok,
                "none" if ok else "wrench_band",
                executed_path_length=exe,
                duration_s=10.0,
                peak_force=0.0,
                metrics={"generated_path_length": gen},
            )
        )
    run.write(root / method / "seed_0" / "results.json")


def test_lengths_and_ratios_to_two_phase(tmp_path: Path) -> None:
    _write(tmp_path, "two_phase", [(0.2, 0.25, True), (0.3, 0.35, True), (0.4, 0.45, False)])
    _write(tmp_path, "tpgmm_k8", [(0.3, 0.2, True), (0.3, 0.3, False), (0.6, 0.5, True)])
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "path_lengths.py"),
            str(tmp_path),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {
        (r["method"], r["quantity"], r["episodes"]): r
        for r in csv.DictReader((tmp_path / "o" / "path_lengths.csv").open())
        if r["condition"] == "novel_initial"
    }
    r = rows[("tpgmm_k8", "generated", "successful")]
    assert (int(r["n"]), float(r["mean"])) == (2, pytest.approx(0.45))
    assert float(r["ratio_of_means"]) == pytest.approx(0.45 / 0.25)  # two_phase's successful: 0.2, 0.3
    # paired: only episode 0 succeeded for both (0.3 / 0.2)
    assert (int(r["paired_n"]), float(r["paired_ratio_mean"])) == (1, pytest.approx(1.5))
    r = rows[("tpgmm_k8", "executed", "all")]
    assert float(r["paired_ratio_mean"]) == pytest.approx(
        statistics.mean([0.2 / 0.25, 0.3 / 0.35, 0.5 / 0.45])
    )
    # the paper's Table 2 (K = 8 / proposed, per start pose)
    paper = [1.118 / 0.8914, 1.1525 / 0.846, 1.1006 / 0.9149, 1.0866 / 0.8426]
    assert float(r["paper_paired_ratio_mean"]) == pytest.approx(statistics.mean(paper))
    assert "| tpgmm_k8 |" in (tmp_path / "o" / "path_lengths.md").read_text()
