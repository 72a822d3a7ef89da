"""Summaries of the scripted demonstrations of every task, to compare code versions record by record.

For each task and seed: success, number of recorded steps, final EE position / quaternion, the last
wrench, the peak |f| of the recorded wrench and the insertion depth. A speed change that keeps the
control law moves these only by rounding amplified through contact; ``--compare`` lists every value
that differs between two files (relative 1e-9, the golden-record tolerance).

Run: ``python benchmarks/demo_records.py --out before.json [--n 5]`` on one version, again on the
other, then ``python benchmarks/demo_records.py --compare before.json after.json``.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

TASKS = ("pcb_insertion", "peg_in_hole", "snap_fit")


def summaries(n: int, seed: int) -> dict[str, list[dict]]:
    """Per task, one summary dict per demonstration ``seed .. seed + n - 1``."""
    from lfd_torch.sim.demonstrators import ScriptedDemonstrator

    out: dict[str, list[dict]] = {}
    for task in TASKS:
        demo = ScriptedDemonstrator(task)
        rows = []
        for i in range(n):
            rec = demo.demonstrate(seed + i)
            w = np.asarray(rec["wrench"])
            rows.append(
                {
                    "seed": seed + i,
                    "success": bool(rec["success"]),
                    "failure_reason": rec["info"]["failure_reason"],
                    "n_steps": int(w.shape[0]),
                    "final_position": [float(x) for x in rec["ee_position"][-1]],
                    "final_quaternion": [float(x) for x in rec["ee_quaternion"][-1]],
                    "final_wrench": [float(x) for x in w[-1]],
                    "peak_force": float(np.linalg.norm(w[:, :3], axis=1).max()),
                    "insertion_depth": float(rec["info"]["insertion_depth"]),
                    "max_force": float(rec["info"]["max_force"]),
                }
            )
        out[task] = rows
        demo.env.close()
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def compare(before: dict, after: dict) -> list[str]:
    """Lines ``task seed field: before -> after`` for every value that moved."""
    lines = []
    for task, rows in before.items():
        for r0, r1 in zip(rows, after[task], strict=True):
            for k, v0 in r0.items():
                if not _same(v0, r1[k]):
                    lines.append(f"{task} seed {r0['seed']} {k}: {v0} -> {r1[k]}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    args = ap.parse_args()
    if args.compare:
        a, b = (json.load(open(p)) for p in args.compare)
        lines = compare(a, b)
        print(f"{len(lines)} values moved")
        print("\n".join(lines))
        return
    res = summaries(args.n, args.seed)
    text = json.dumps(res, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print(text)


if __name__ == "__main__":
    main()
