"""experiments/per_set_table.py: success per method and demonstration set, sweeps side by side."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _write(root: Path, method: str, seed: int, outcomes: list[tuple[str, bool, str]], complete: bool) -> None:
    from lfd_torch.eval.results import EpisodeRecord, RunResults

    run = RunResults("t", method, seed, {}, "x", {}, complete=complete)
    for i, (cond, ok, why) in enumerate(outcomes):
        run.episodes.append(EpisodeRecord(method, cond, seed, i, ok, why, 0.2, 9.0, 1.0))
    run.write(root / method / f"seed_{seed}" / "results.json")


def test_per_set_and_total_rows(tmp_path: Path) -> None:
    a, b = tmp_path / "bic", tmp_path / "heldout"
    _write(a, "two_phase", 0, [("retrieval", True, "none"), ("novel_goal", False, "wrench_band")], True)
    _write(a, "two_phase", 1, [("retrieval", True, "none"), ("novel_initial", True, "none")], False)
    _write(b, "two_phase", 0, [("retrieval", False, "not_seated")], True)
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "per_set_table.py"),
            str(a),
            str(b),
            "--label",
            f"{a}=BIC",
            "--label",
            f"{b}=held-out",
            "--out",
            str(tmp_path / "t.md"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = (tmp_path / "t.md").read_text().splitlines()
    assert "| BIC | two_phase | 0 | 1/1 | - | 0/1 | 1/2 | wrench_band 1 |" in lines
    assert "| BIC | two_phase | 1 (partial) | 1/1 | 1/1 | - | 2/2 | - |" in lines
    assert "| BIC | two_phase | all (partial) | 2/2 | 1/1 | 0/1 | 3/4 | wrench_band 1 |" in lines
    assert "| held-out | two_phase | all | 0/1 | - | - | 0/1 | not_seated 1 |" in lines
