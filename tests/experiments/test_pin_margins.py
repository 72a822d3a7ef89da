"""experiments/pin_margins.py: fits a method on a recorded set, reports the plans' and an executed
episode's pin margins."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_pin_margins_table_for_one_set(tmp_path: Path) -> None:
    from lfd_torch.eval.results import EpisodeRecord, RunResults

    def record(i: int, condition: str, success: bool) -> EpisodeRecord:
        return EpisodeRecord(
            "two_phase",
            condition,
            0,
            i,
            success,
            "none",
            0.2,
            9.0,
            1.0,
            metrics={"generated_path_length": 0.2},
        )

    run = RunResults("pin_margins_test", "two_phase", 0, {}, "x", {}, complete=True)
    run.episodes = [record(i, "retrieval", i < 2) for i in range(3)] + [record(0, "novel_goal", True)]
    run.write(tmp_path / "sweep" / "two_phase" / "seed_0" / "results.json")
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "pin_margins.py"),
            "--seeds",
            "0",
            "--work",
            str(tmp_path / "work"),
            "--results",
            str(tmp_path / "sweep"),
            "--rollouts",
            "1",
            "env=pcb_insertion",  # task v0: the margins asserted below are v0's
            "dataset.n_demos=3",
            "method.params.approach.ks=[6]",
            "method.params.assembly.ks=[8]",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| 0 |")]
    assert rows, proc.stdout
    cells = [c.strip() for c in rows[-1].strip("|").split("|")]
    assert cells[1].startswith("approach ") and "assembly " in cells[1]
    margins = [float(c) for c in cells[2:6]]
    assert all(math.isfinite(m) for m in margins)
    # the demonstrations clear the pin tops by less than the 0.275 mm slot and drop within the clearance
    assert -0.05 < margins[1] < 0.3 and 0.0 <= margins[3] <= 0.25
    executed, speed = float(cells[6]), float(cells[7])  # one rolled-out episode each
    assert 0.0 <= executed < 1.0  # it comes down to the pins (it cannot go through them)
    assert 1.0 < speed < 100.0  # mm/s where it comes down at the corner
    lo, hi = (float(x) for x in cells[8].split("-"))  # the plans' last point above the seat [mm]
    assert 0.0 <= lo <= hi < 3.0
    assert cells[10] == "2/3"  # retrieval episodes only, joined from --results
    assert (tmp_path / "work" / "seed_0" / "dataset" / "meta" / "info.json").exists()


def test_teacher_table_reports_each_set(tmp_path: Path) -> None:
    import json

    sys.path.insert(0, str(ROOT / "experiments"))
    from pin_margins import teacher_table

    groups = {"pins": 0.02, "walls": 0.008, "lip": 0.01, "seat": 0.01, "obstacles": 0.01}
    rep = {
        "seeds": [1000, 1002],
        "discarded": [{"seed": 1001, "feature": "obstacles", "clearance": 0.0003}],
        "clearances": [
            {"approach": groups, "assembly": {"pins": 0.00041, "lip": 0.00046, "obstacles": 0.006}},
            {
                "approach": {**groups, "walls": 0.0075},
                "assembly": {"pins": 0.0004, "lip": 0.00047, "obstacles": 0.006},
            },
        ],
        "approach_clearance": 0.0005,
    }
    for method in ("two_phase", "tpgmm_k8"):  # every method's job of a set records the same set
        d = tmp_path / method / "seed_1"
        d.mkdir(parents=True)
        (d / "dataset.teacher.json").write_text(json.dumps(rep))
    lines = teacher_table(tmp_path)
    assert len(lines) == 3
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:3] == ["1", "2", "1001 (obstacles 0.30)"]
    assert cells[4] == "7.50" and cells[8] == "0.40" and cells[9] == "0.46"


def test_teacher_table_reports_the_robot_links_on_v2(tmp_path: Path) -> None:
    """PCB v2's report adds the robot links' smallest distance to the fixed obstacles and its pair."""
    import json

    sys.path.insert(0, str(ROOT / "experiments"))
    from pin_margins import teacher_table

    groups = {"pins": 0.02, "walls": 0.008, "lip": 0.01, "seat": 0.01, "obstacles": 0.01}
    asm = {"pins": 0.0004, "lip": 0.00047, "obstacles": 0.006}
    rep = {
        "seeds": [0, 2],
        "discarded": [
            {
                "seed": 1,
                "feature": "robot_obstacles",
                "clearance": 0.0002,
                "pair": "panda_link7_col0 / obstacle_camera",
            }
        ],
        "clearances": [
            {"approach": {**groups, "robot_obstacles": 0.01}, "assembly": asm, "robot_pair": None},
            {
                "approach": {**groups, "robot_obstacles": 0.0015},
                "assembly": asm,
                "robot_pair": "panda_link7_col0 / obstacle_camera",
            },
        ],
        "approach_clearance": 0.0005,
        "robot_clearance": 0.0005,
    }
    d = tmp_path / "two_phase" / "seed_0"
    d.mkdir(parents=True)
    (d / "dataset.teacher.json").write_text(json.dumps(rep))
    lines = teacher_table(tmp_path)
    assert lines[0].endswith("| approach: robot links (closest pair) |")
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[2] == "1 (robot_obstacles 0.20)"
    assert cells[-1] == "1.50 (panda_link7_col0 / obstacle_camera, demo 1)"
