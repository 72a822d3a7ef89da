"""experiments/seed000_figures.py: Figs. 8-13 for one demonstration set (a small v0 run end to end)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location(
        "seed000_figures", ROOT / "experiments" / "seed000_figures.py"
    )
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def test_phase_cut_and_remaining_path() -> None:
    fig = _script()
    p = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 0.05], [0.0, 0.0, 0.02], [0.01, 0.0, 0.0]])
    assert fig.approach_end(p, np.array([0.0, 0.0, 0.03])) == 2  # closest to the pre-assembly position
    a, b = fig.split_lengths(p, np.array([0.0, 0.0, 0.03]))
    assert (a, b) == (pytest.approx(0.08), pytest.approx(np.hypot(0.01, 0.02)))
    rem = fig.remaining_path(p)
    assert np.allclose(
        rem, [0.05 + 0.03 + np.hypot(0.01, 0.02), 0.03 + np.hypot(0.01, 0.02), np.hypot(0.01, 0.02), 0]
    )


def test_figures_for_a_small_v0_set(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "seed000_figures.py"),
            "--out",
            str(out),
            "--methods",
            "two_phase",
            "--retrieval",
            "1",
            "--novel",
            "1",
            "--work",
            str(tmp_path / "work"),
            "env=pcb_insertion",
            "dataset.n_demos=3",
            "method.params.approach.ks=[4]",
            "method.params.assembly.ks=[6]",
        ],
        capture_output=True,
        text=True,
        timeout=400,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == [
        "fig08_gaussians_two_phase.png",
        "fig09_retrieval.png",
        "fig10_orientation_retrieval.png",
        "fig11_wrench_retrieval.png",
        "fig12_novel_initial.png",
        "fig13_orientation_novel_initial.png",
    ]
    assert "retrieval two_phase [(" in proc.stdout
    assert "| retrieval | two_phase | 1 |" in proc.stdout  # the split path lengths
