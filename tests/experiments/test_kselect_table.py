"""experiments/kselect_table.py fits the demonstrations the experiments fit (failed ones dropped)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_kselect_table_drops_failed_demonstrations_as_the_runner_does(tmp_path: Path) -> None:
    from lfd_torch.data import DemonstrationSet
    from lfd_torch.sim import record_demonstrations

    demos = record_demonstrations("pcb_insertion", 3, seed=0, progress=False)
    marked = DemonstrationSet(
        [d if i != 1 else d.replace(success=False) for i, d in enumerate(demos)],
        fps=demos.fps,
        robot_type=demos.robot_type,
    )
    marked.to_lerobot(tmp_path / "seed_0" / "dataset", repo_id="local/test", overwrite=True)
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "kselect_table.py"),
            str(tmp_path / "seed_0" / "dataset"),
            "--criteria",
            "bic",
            "--baseline",
        ],
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    header = next(line for line in proc.stdout.splitlines() if line.startswith("| set |"))
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| seed_0 |"))
    cells = dict(
        zip(
            [c.strip() for c in header.strip("|").split("|")],
            [c.strip() for c in row.strip("|").split("|")],
            strict=True,
        )
    )
    assert cells["demos used (of)"] == "2 (3)"
