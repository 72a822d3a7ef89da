"""Path lengths of a seed 000 sweep against the paper's Tables 1-2, in metres and as ratios to two_phase.

    python experiments/path_lengths.py results/two_phase_vs_tpgmm_v2 [--out DIR]

Reads every ``results.json`` under the sweep directory (``experiments/compare.py``'s
:func:`~lfd_torch.eval.compare.collect_episodes`; evaluation records only) and, per method and condition
(``novel_initial`` = Table 2: new start poses, goal fixed; ``retrieval`` = Table 1), reports the
generated (``metrics["generated_path_length"]``, the planned position path) and the executed
(``executed_path_length``, the measured end-effector path) lengths as mean / sd / n over the episodes of
all demonstration sets pooled, for the successful episodes and for all episodes, beside the paper's
numbers (:data:`lfd_torch.eval.paper.PAPER_LENGTHS`, real robot).

The paper's workspace is larger than the simulated one (its paths are 0.7-1.2 m long, ours 0.25-0.3 m),
so it also reports each method's length relative to two_phase's, two ways:

* ratio of means: ``mean(method) / mean(two_phase)`` over the selected episodes;
* paired: ``length(method, e) / length(two_phase, e)`` per episode ``e`` (the same demonstration set,
  condition and episode index, i.e. the same start and goal for every method), mean / sd / n over the
  episodes where both are selected ("successful": both succeeded). The paper's Tables 1-2 are paired
  the same way (one column per start pose).

Writes ``path_lengths.md`` (the tables) and ``path_lengths.csv`` (one row per method, condition,
quantity and episode selection) into ``--out`` (default: the sweep directory).
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from lfd_torch.eval.compare import collect_episodes
from lfd_torch.eval.paper import PAPER_LENGTHS

#: the order of the seed 000 methods in the tables (others follow alphabetically)
METHOD_ORDER = ("two_phase", "two_phase_k8_5", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic")
CONDITIONS = ("novel_initial", "retrieval")
QUANTITIES = {"generated": "generated_path_length", "executed": "executed_path_length"}
SELECTIONS = ("successful", "all")
REFERENCE = "two_phase"
TABLE = {"novel_initial": "Table 2", "retrieval": "Table 1"}


def _length(e: dict[str, Any], quantity: str) -> float:
    key = QUANTITIES[quantity]
    v = e.get(key) if key in e else (e.get("metrics") or {}).get(key)
    return float("nan") if v is None else float(v)


def mean_sd_n(values: Iterable[float]) -> tuple[float, float, int]:
    """Mean, sample standard deviation (ddof 1; 0 for one value) and count of the finite values
    (NaN, NaN, 0 for none)."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return float("nan"), float("nan"), 0
    sd = statistics.stdev(vals) if len(vals) > 1 else 0.0
    return statistics.mean(vals), sd, len(vals)


def _fmt(m: float, s: float, n: int, digits: int = 3) -> str:
    return "-" if n == 0 else f"{m:.{digits}f} ± {s:.{digits}f} ({n})"


def _order(methods: Iterable[str]) -> list[str]:
    ms = set(methods)
    return [m for m in METHOD_ORDER if m in ms] + sorted(ms - set(METHOD_ORDER))


def path_length_rows(episodes: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (method, condition, quantity, selection): our mean / sd / n, the ratio of means and
    the paired ratio to :data:`REFERENCE`, and the paper's numbers and ratios where it has them.

    :param episodes: evaluation records (dicts of :class:`~lfd_torch.eval.results.EpisodeRecord`).
    """
    by_key: dict[tuple[str, str], dict[tuple[int, int], dict[str, Any]]] = {}
    for e in episodes:
        if e.get("stage", "eval") != "eval" or e["condition"] not in CONDITIONS:
            continue
        by_key.setdefault((e["method"], e["condition"]), {})[(int(e["seed"]), int(e["episode"]))] = e
    rows = []
    for cond in CONDITIONS:
        ref = by_key.get((REFERENCE, cond), {})
        paper_ref = PAPER_LENGTHS.get((REFERENCE, cond))
        for method in _order(m for m, c in by_key if c == cond):
            eps = by_key[(method, cond)]
            paper = PAPER_LENGTHS.get((method, cond))
            for quantity in QUANTITIES:
                for sel in SELECTIONS:
                    keep = [e for e in eps.values() if sel == "all" or e["success"]]
                    m, s, n = mean_sd_n(_length(e, quantity) for e in keep)
                    row: dict[str, Any] = {
                        "method": method,
                        "condition": cond,
                        "quantity": quantity,
                        "episodes": sel,
                        "mean": m,
                        "sd": s,
                        "n": n,
                    }
                    ref_keep = [e for e in ref.values() if sel == "all" or e["success"]]
                    rm, _, rn = mean_sd_n(_length(e, quantity) for e in ref_keep)
                    row["ratio_of_means"] = m / rm if n and rn else float("nan")
                    pairs = []
                    for k, e in eps.items():
                        r = ref.get(k)
                        if r is None or (sel == "successful" and not (e["success"] and r["success"])):
                            continue
                        a, b = _length(e, quantity), _length(r, quantity)
                        if math.isfinite(a) and math.isfinite(b) and b > 0:
                            pairs.append(a / b)
                    row["paired_ratio_mean"], row["paired_ratio_sd"], row["paired_n"] = mean_sd_n(pairs)
                    # the paper's lengths are of the generated trajectories, every episode listed
                    pm, ps, pn = mean_sd_n(paper or [])
                    row.update(paper_mean=pm, paper_sd=ps, paper_n=pn)
                    if paper and paper_ref and len(paper) == len(paper_ref):
                        row["paper_ratio_of_means"] = pm / statistics.mean(paper_ref)
                        pr = mean_sd_n(a / b for a, b in zip(paper, paper_ref, strict=True))
                        row["paper_paired_ratio_mean"], row["paper_paired_ratio_sd"] = pr[0], pr[1]
                    else:
                        row["paper_ratio_of_means"] = float("nan")
                        row["paper_paired_ratio_mean"] = row["paper_paired_ratio_sd"] = float("nan")
                    rows.append(row)
    return rows


def to_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Two tables per condition: lengths [m] beside the paper's, and ratios to two_phase beside the
    paper's ratios."""
    out = []
    for cond in CONDITIONS:
        rs = [r for r in rows if r["condition"] == cond]
        if not rs:
            continue
        table = TABLE[cond]
        out.append(f"### {cond} (seed 000 {table})\n")
        out.append(
            "Lengths [m], mean ± sd (n episodes), all demonstration sets pooled; the paper's are the "
            "generated trajectories of all its episodes.\n"
        )
        out.append(
            "| method | generated, successful | generated, all | executed, successful | executed, all "
            f"| paper ({table}, generated) |"
        )
        out.append("|---|---:|---:|---:|---:|---:|")
        for method in _order({r["method"] for r in rs}):
            cell = {(r["quantity"], r["episodes"]): r for r in rs if r["method"] == method}
            first = cell[("generated", "successful")]
            line = f"| {method} |"
            for q in QUANTITIES:
                for sel in SELECTIONS:
                    r = cell[(q, sel)]
                    line += f" {_fmt(r['mean'], r['sd'], r['n'])} |"
            line += f" {_fmt(first['paper_mean'], first['paper_sd'], first['paper_n'])} |"
            out.append(line)
        out.append("")
        out.append(
            f"Ratio to {REFERENCE}: ratio of means / paired mean ± sd (n pairs: same set, condition and "
            "episode; 'successful': both succeeded).\n"
        )
        out.append(
            "| method | generated, successful | generated, all | executed, successful | executed, all "
            f"| paper ({table}): ratio of means / paired |"
        )
        out.append("|---|---:|---:|---:|---:|---:|")
        for method in _order({r["method"] for r in rs}):
            if method == REFERENCE:
                continue
            cell = {(r["quantity"], r["episodes"]): r for r in rs if r["method"] == method}
            line = f"| {method} |"
            for q in QUANTITIES:
                for sel in SELECTIONS:
                    r = cell[(q, sel)]
                    if r["paired_n"] == 0:
                        line += " - |"
                    else:
                        line += (
                            f" {r['ratio_of_means']:.3f} / {r['paired_ratio_mean']:.3f} ± "
                            f"{r['paired_ratio_sd']:.3f} ({r['paired_n']}) |"
                        )
            p = cell[("generated", "successful")]
            if math.isfinite(p["paper_ratio_of_means"]):
                line += (
                    f" {p['paper_ratio_of_means']:.3f} / {p['paper_paired_ratio_mean']:.3f} ± "
                    f"{p['paper_paired_ratio_sd']:.3f} ({p['paper_n']}) |"
                )
            else:
                line += " - |"
            out.append(line)
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path, help="directory with the runs' results.json files")
    ap.add_argument("--out", type=Path, default=None, help="where to write (default: the sweep dir)")
    args = ap.parse_args(argv)
    if not args.sweep.is_dir():
        raise SystemExit(f"{args.sweep}: not a directory")
    episodes, runs = collect_episodes(args.sweep)
    if not episodes:
        raise SystemExit(f"{args.sweep}: no episode records in any results.json")
    rows = path_length_rows(episodes)
    if not rows:
        raise SystemExit(f"{args.sweep}: no evaluation records of the conditions {list(CONDITIONS)}")
    out = args.out or args.sweep
    out.mkdir(parents=True, exist_ok=True)
    md = to_markdown(rows)
    incomplete = [r["path"] for r in runs if not r["complete"]]
    if incomplete:
        md += f"\n{len(incomplete)} of {len(runs)} runs are incomplete.\n"
    (out / "path_lengths.md").write_text(md)
    with (out / "path_lengths.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
