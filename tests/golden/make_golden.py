"""Write the golden episode records of the seed 000 quick experiment on PCB task v0.

Usage (from the repository root, after running the quick experiment)::

    .venv/bin/python experiments/run.py experiment=two_phase_vs_tpgmm_quick paths.output_root=/tmp/g
    .venv/bin/python tests/golden/make_golden.py /tmp/g/two_phase_vs_tpgmm_quick/multirun

A change that alters these records on purpose regenerates this file in its own commit and lists the
records that moved in its note (``tests/experiments/test_golden_records.py`` compares).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

GOLDEN = Path(__file__).with_name("seed000_quick_v0.json")
#: the per-episode values the golden test compares (issue 11: success, failure reason, lengths,
#: duration, peak force; plus the number of controller steps)
FIELDS = (
    "method",
    "condition",
    "episode",
    "success",
    "failure_reason",
    "generated_path_length",
    "executed_path_length",
    "duration_s",
    "peak_force",
)


def episode_key_values(record: dict) -> dict:
    """The compared values of one episode record: a key from the record, or (schema 2, issue 11) from
    its ``metrics`` (``generated_path_length``); ``n_steps`` from the record or (schema 1) its extras."""
    out = {k: record[k] if k in record else record["metrics"][k] for k in FIELDS}
    out["n_steps"] = record.get("n_steps", record.get("extras", {}).get("n_steps"))
    return out


def collect(sweep: Path) -> dict:
    runs = {}
    revisions = set()
    for path in sorted(sweep.rglob("results.json")):
        res = json.loads(path.read_text())
        runs[res["method"]] = [episode_key_values(e) for e in res["episodes"]]
        revisions.add(res["provenance"]["git_revision"])
    return {"git_revision": sorted(revisions), "runs": runs}


if __name__ == "__main__":
    data = collect(Path(sys.argv[1]))
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")
    print(f"{GOLDEN}: {sum(len(v) for v in data['runs'].values())} episodes at {data['git_revision']}")
