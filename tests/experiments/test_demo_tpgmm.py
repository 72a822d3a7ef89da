"""The simulation-free model demo (experiments/demo_tpgmm.py) runs to its table and plots."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_demo_tpgmm_writes_table_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "demo_tpgmm.py"),
            "--out",
            str(out),
            "--demos",
            "9",
            "--novel",
            "10",
            "--steps",
            "100",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={
            "OMP_NUM_THREADS": "1",
            "HF_HUB_OFFLINE": "1",
            "HF_HOME": str(tmp_path / "hf"),
            "PATH": "/usr/bin:/bin",
        },
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("results.md", "results.csv", "results.json", "tpgmm_demo.png", "frame_weights.png"):
        assert (out / name).stat().st_size > 0, name
    res = json.loads((out / "results.json").read_text())
    assert res["selection"]["best_k"] >= 2
    assert {r["method"] for r in res["rows"]} == {"tp-gmr", "alpha-tp-gmr"}
    # every generated trajectory ends near its goal (metres -> mm)
    assert all(r["final_position_error_mm"] < 20.0 for r in res["rows"])
