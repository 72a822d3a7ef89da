"""Success per method and demonstration set (run seed) of one or more sweeps, as a markdown table.

    python experiments/per_set_table.py results/kselect_v1/full_heldout [more dirs] [--label DIR=LABEL ...]

Reads every ``results.json`` under the given directories (evaluation records only) and prints, per
(label, method, set): ``k/n`` successful episodes per condition and in all, and the failure reasons with
their counts; then one row per (label, method) over all sets. ``--label`` names a directory's rows
(default: the directory's path), e.g. to put a BIC sweep and a held-out sweep of the same methods side by
side. Incomplete runs are marked ``(partial)``.
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lfd_torch.eval.compare import collect_episodes

CONDITIONS = ("retrieval", "novel_initial", "novel_goal")


def per_set_rows(labelled: Sequence[tuple[str, Sequence[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """``[{label, method, set, complete, <condition>: (k, n), all: (k, n), failures: Counter}]`` per
    (label, method, set), in input order, then ``set = "all"`` per (label, method)."""
    rows: list[dict[str, Any]] = []
    for label, episodes in labelled:
        groups: dict[tuple[str, Any], dict[str, Any]] = {}
        for e in episodes:
            if e.get("stage", "eval") != "eval" or e["condition"] not in CONDITIONS:
                continue
            for key in ((e["method"], int(e["seed"])), (e["method"], "all")):
                g = groups.setdefault(
                    key,
                    {"label": label, "method": key[0], "set": key[1], "complete": True, "failures": Counter()}
                    | {c: [0, 0] for c in (*CONDITIONS, "all")},
                )
                for c in (e["condition"], "all"):
                    g[c][0] += bool(e["success"])
                    g[c][1] += 1
                if not e["success"]:
                    g["failures"][e["failure_reason"]] += 1
                g["complete"] &= bool(e.get("_complete", True))
        per_set = sorted(
            (g for k, g in groups.items() if k[1] != "all"), key=lambda g: (g["method"], g["set"])
        )
        totals = sorted((g for k, g in groups.items() if k[1] == "all"), key=lambda g: g["method"])
        rows += per_set + totals
    return rows


def to_markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = [
        "| sweep | method | set | retrieval | novel_initial | novel_goal | all | failures |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        cells = [f"{r[c][0]}/{r[c][1]}" if r[c][1] else "-" for c in (*CONDITIONS, "all")]
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].most_common()) or "-"
        s = str(r["set"]) + ("" if r["complete"] else " (partial)")
        lines.append(f"| {r['label']} | {r['method']} | {s} | " + " | ".join(cells) + f" | {fails} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("--label", action="append", default=[], help="DIR=LABEL (repeatable)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this file")
    args = ap.parse_args(argv)
    labels = {}
    for item in args.label:
        if "=" not in item:
            raise SystemExit(f"--label expects DIR=LABEL, got {item!r}")
        d, lab = item.split("=", 1)
        labels[Path(d).resolve()] = lab
    labelled = []
    for d in args.dirs:
        if not d.is_dir():
            raise SystemExit(f"{d}: not a directory")
        episodes, _ = collect_episodes(d)
        if not episodes:
            raise SystemExit(f"{d}: no episode records in any results.json")
        labelled.append((labels.get(d.resolve(), str(d)), episodes))
    md = to_markdown(per_set_rows(labelled))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(md + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
