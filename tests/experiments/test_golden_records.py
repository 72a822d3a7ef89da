"""Golden episode records: the seed 000 quick experiment on PCB task v0 reproduces the records made
at commit a4b3350 (before the one-interface change of issue 11) and regenerated at 3bd7151 (the shared
numpy slerp in the scripted teacher, see ``tests/golden/CHANGES.md``), episode by episode.

Discrete values (success, failure reason, steps) must be equal; floats equal to 1e-9 relative (bitwise
on the machine that made them; the tolerance only admits last-bit BLAS differences between CPUs, far
below what a changed control law or plan moves). A change that alters the records on purpose
regenerates ``tests/golden/seed000_quick_v0.json`` with ``tests/golden/make_golden.py`` in its own
commit and lists what moved.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parents[1] / "golden"
_spec = importlib.util.spec_from_file_location("make_golden", GOLDEN_DIR / "make_golden.py")
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)


def _differences(golden: dict, new: dict) -> list[str]:
    out = []
    for method, episodes in golden["runs"].items():
        got = new["runs"].get(method)
        if got is None or len(got) != len(episodes):
            out.append(f"{method}: {0 if got is None else len(got)} episodes, golden {len(episodes)}")
            continue
        for g, n in zip(episodes, got, strict=True):
            for key, gv in g.items():
                nv = n[key]
                same = (
                    math.isclose(gv, nv, rel_tol=1e-9, abs_tol=1e-12)
                    if isinstance(gv, float) and isinstance(nv, float)
                    else gv == nv
                )
                if not same:
                    out.append(f"{method} {g['condition']} #{g['episode']} {key}: {nv!r} != golden {gv!r}")
    return out


def test_quick_experiment_reproduces_golden_records(run_cli, tmp_path):
    run_cli("experiment=two_phase_vs_tpgmm_quick", "eval.progress=false", "eval.plots=false", timeout=900)
    new = make_golden.collect(tmp_path / "out" / "two_phase_vs_tpgmm_quick" / "multirun")
    golden = json.loads((GOLDEN_DIR / "seed000_quick_v0.json").read_text())
    assert sorted(new["runs"]) == sorted(golden["runs"])
    diffs = _differences(golden, new)
    assert not diffs, f"{len(diffs)} values moved:\n" + "\n".join(diffs[:40])
