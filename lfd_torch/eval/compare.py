"""Aggregate a sweep's runs into one table: mean and spread over seeds, per method and condition.

Every ``results.json`` below a directory is read (any nesting: Hydra multirun, several sweeps, single
runs); only the required episode keys are used, so results of later methods with more keys aggregate
too. Per (method, condition): each seed's success rate and mean metrics over its episodes, then the
mean and the sample standard deviation of those per-seed values over seeds (``±`` 0 for one seed).
Sample sizes stand beside every rate: seeds and episodes. Paper numbers (seed 000 Tables 1-2) sit
beside ours.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lfd_torch.eval.config import CONDITIONS
from lfd_torch.eval.paper import paper_summary
from lfd_torch.eval.results import REQUIRED_EPISODE_KEYS, load_results

__all__ = ["SummaryRow", "collect_episodes", "summarize", "to_markdown", "write_csv", "compare_dir"]

METHOD_ORDER = ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic")
METRICS = ("generated_path_length", "executed_path_length", "duration_s", "peak_force")


@dataclass
class SummaryRow:
    """One (method, condition) line of the table."""

    method: str
    condition: str
    n_seeds: int
    n_episodes: int
    n_success: int
    success_mean: float
    success_std: float
    metrics: dict[str, tuple[float, float]] = field(default_factory=dict)
    failures: dict[str, int] = field(default_factory=dict)
    incomplete_runs: int = 0


def collect_episodes(root: str | Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """All episode records under ``root`` and one info dict per run file (path, complete, ...)."""
    episodes: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    for path in sorted(Path(root).rglob("results.json")):
        try:
            res = load_results(path)
        except (ValueError, OSError):
            continue
        runs.append(
            {
                "path": str(path),
                "method": res.get("method"),
                "seed": res.get("seed"),
                "complete": bool(res.get("complete")),
                "timing": res.get("timing", {}),
            }
        )
        for ep in res.get("episodes", []):
            if all(k in ep for k in REQUIRED_EPISODE_KEYS):
                e = {k: ep[k] for k in REQUIRED_EPISODE_KEYS}
                e["_complete"] = bool(res.get("complete"))
                episodes.append(e)
    return episodes, runs


def _mean_std(values: list[float]) -> tuple[float, float]:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    if not vals:
        return float("nan"), float("nan")
    if len(vals) == 1:
        return vals[0], 0.0
    return statistics.mean(vals), statistics.stdev(vals)


def _order(key: tuple[str, str]) -> tuple[int, str, int, str]:
    m, c = key
    mi = METHOD_ORDER.index(m) if m in METHOD_ORDER else len(METHOD_ORDER)
    ci = CONDITIONS.index(c) if c in CONDITIONS else len(CONDITIONS)
    return (mi, m, ci, c)


def summarize(episodes: list[dict[str, Any]]) -> list[SummaryRow]:
    """Per (method, condition) mean and spread over seeds (see the module docstring)."""
    groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for e in episodes:
        groups[(str(e["method"]), str(e["condition"]))][int(e["seed"])].append(e)
    rows = []
    for key in sorted(groups, key=_order):
        per_seed = groups[key]
        rates = [statistics.mean(float(bool(e["success"])) for e in eps) for eps in per_seed.values()]
        s_mean, s_std = _mean_std(rates)
        metrics = {}
        for m in METRICS:
            seed_means = []
            for eps in per_seed.values():
                v = [float(e[m]) for e in eps if e[m] is not None and not math.isnan(float(e[m]))]
                seed_means.append(statistics.mean(v) if v else float("nan"))
            metrics[m] = _mean_std(seed_means)
        all_eps = [e for eps in per_seed.values() for e in eps]
        fails = Counter(str(e["failure_reason"]) for e in all_eps if not e["success"])
        rows.append(
            SummaryRow(
                method=key[0],
                condition=key[1],
                n_seeds=len(per_seed),
                n_episodes=len(all_eps),
                n_success=sum(bool(e["success"]) for e in all_eps),
                success_mean=s_mean,
                success_std=s_std,
                metrics=metrics,
                failures=dict(fails.most_common()),
                incomplete_runs=len({e["seed"] for e in all_eps if not e["_complete"]}),
            )
        )
    return rows


def _fmt(ms: tuple[float, float], digits: int = 3, n_seeds: int = 2) -> str:
    m, s = ms
    if math.isnan(m):
        return "-"
    if n_seeds < 2:  # no spread over seeds to show
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def to_markdown(rows: list[SummaryRow]) -> str:
    """The comparison table (markdown)."""
    head = (
        "| method | condition | seeds | episodes | success (mean ± sd over seeds) | generated length [m] "
        "| executed length [m] | duration [s] | peak force [N] | failures | paper success "
        "| paper length [m] |"
    )
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        p = paper_summary(r.method, r.condition)
        fails = ", ".join(f"{k} {v}" for k, v in r.failures.items()) or "-"
        inc = f" ({r.incomplete_runs} incomplete)" if r.incomplete_runs else ""
        n = r.n_seeds
        rate = f"{100 * r.success_mean:.1f}%" + (f" ± {100 * r.success_std:.1f}" if n > 1 else "")
        met = r.metrics
        lines.append(
            f"| {r.method} | {r.condition} | {n}{inc} | {r.n_episodes} | "
            f"{rate} ({r.n_success}/{r.n_episodes}) | "
            f"{_fmt(met['generated_path_length'], 3, n)} | {_fmt(met['executed_path_length'], 3, n)} | "
            f"{_fmt(met['duration_s'], 2, n)} | {_fmt(met['peak_force'], 1, n)} | {fails} | "
            f"{p['paper_success']} | {p['paper_length']} |"
        )
    return "\n".join(lines) + "\n"


def write_csv(rows: list[SummaryRow], path: str | Path) -> Path:
    """The table as CSV, numbers unformatted (one column per mean and per spread)."""
    path = Path(path)
    cols = ["method", "condition", "n_seeds", "n_episodes", "n_success", "success_mean", "success_std"]
    for m in METRICS:
        cols += [f"{m}_mean", f"{m}_std"]
    cols += ["failures", "paper_success", "paper_length"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            p = paper_summary(r.method, r.condition)
            vals: list[Any] = [r.method, r.condition, r.n_seeds, r.n_episodes, r.n_success]
            vals += [r.success_mean, r.success_std]
            for m in METRICS:
                vals += list(r.metrics[m])
            vals += [
                ";".join(f"{k}:{v}" for k, v in r.failures.items()),
                p["paper_success"],
                p["paper_length"],
            ]
            w.writerow(vals)
    return path


def compare_dir(root: str | Path, out: str | Path | None = None) -> tuple[str, list[SummaryRow]]:
    """Aggregate ``root``; write ``comparison.md`` and ``comparison.csv`` into ``out`` (default root)."""
    episodes, runs = collect_episodes(root)
    rows = summarize(episodes)
    md = to_markdown(rows)
    out = Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    n_inc = sum(not r["complete"] for r in runs)
    note = f"\n{len(runs)} runs read from `{root}`" + (f", {n_inc} incomplete" if n_inc else "") + ".\n"
    (out / "comparison.md").write_text(md + note)
    write_csv(rows, out / "comparison.csv")
    return md, rows
