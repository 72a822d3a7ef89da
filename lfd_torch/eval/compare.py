"""Aggregate a sweep's runs: evaluation table, learning curves and episodes-to-success over seeds.

Every ``results.json`` below a directory is read (any nesting: Hydra multirun, several sweeps, single
runs; schema 1 and 2, :meth:`~lfd_torch.eval.results.EpisodeRecord.from_dict`).

* Evaluation (``stage="eval"`` records), per (method, condition): each seed's success rate and mean
  numbers over its episodes -- the record's ``executed_path_length``, ``duration_s``, ``peak_force``,
  ``return``, ``n_steps`` and every key of its ``metrics`` (``generated_path_length``,
  ``corrections_used``, ...; NaN = not defined for that episode, skipped) -- then the mean and the
  sample standard deviation of those per-seed values over seeds (``±`` 0 for one seed). Sample sizes
  stand beside every rate: seeds and episodes. Paper numbers (seed 000 Tables 1-2) sit beside ours.
  A condition whose records carry a ``group`` in their extras (e.g. the peg's ``angular_error``:
  ``"4 deg"``) has one row per group, ``<condition> (<group>)``, in the order the episodes were written.
* Evaluation during training (``stage="eval"`` records with ``extras["train_episodes"]``, the
  runner's periodic evaluation): not in the table above; per method and training-episode count, the
  success rate and return over seeds (:func:`summarize_periodic`).
* Training (``stage="train"`` records, in the order each run wrote them), per method: the learning
  curve (return and success against the training episode, :func:`learning_curves`) and the episodes
  until the success criterion is first met (:func:`episodes_to_success`: the success rate over the
  last ``window`` training episodes reaches ``threshold``), mean and spread over the seeds that met it.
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
from lfd_torch.eval.results import EpisodeRecord, load_results

__all__ = [
    "SummaryRow",
    "TrainingRow",
    "collect_episodes",
    "compare_dir",
    "episodes_to_success",
    "learning_curves",
    "summarize",
    "summarize_periodic",
    "summarize_training",
    "periodic_markdown",
    "to_markdown",
    "training_markdown",
    "training_runs",
    "write_csv",
]

METHOD_ORDER = ("two_phase", "tpgmm_k8", "tpgmm_k13", "tpgmm_bic")
#: numbers every record has (top-level keys), aggregated beside its metrics
RECORD_NUMBERS = ("executed_path_length", "duration_s", "peak_force", "return", "n_steps")
#: column order and labels of the known numbers (others follow, sorted, under their own name)
LABELS = {
    "generated_path_length": ("generated length [m]", 3),
    "executed_path_length": ("executed length [m]", 3),
    "duration_s": ("duration [s]", 2),
    "peak_force": ("peak force [N]", 1),
    "return": ("return", 3),
    "n_steps": ("steps", 0),
}
#: the default success criterion of :func:`episodes_to_success`
SUCCESS_WINDOW, SUCCESS_THRESHOLD = 10, 0.9


@dataclass
class SummaryRow:
    """One (method, condition) line of the evaluation table.

    :ivar metrics: number name -> (mean, sd) over seeds of the per-seed means.
    """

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


@dataclass
class TrainingRow:
    """One method's training summary over seeds.

    :ivar n_episodes: training episodes per seed (min, max).
    :ivar to_success: episodes-to-success of each seed that met the criterion.
    :ivar final_success: success rate over each seed's last ``window`` training episodes, (mean, sd).
    """

    method: str
    n_seeds: int
    n_episodes: tuple[int, int]
    to_success: list[int]
    to_success_mean_std: tuple[float, float]
    final_success: tuple[float, float]
    final_return: tuple[float, float]
    window: int
    threshold: float


def collect_episodes(root: str | Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """All episode records under ``root`` (schema-2 dicts, file order kept, ``_complete`` added) and one
    info dict per run file (path, complete, ...). Files that are not results and records without the
    required keys are skipped."""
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
                "schema_version": res.get("schema_version"),
            }
        )
        for ep in res.get("episodes", []):
            try:
                e = EpisodeRecord.from_dict(ep).as_dict()
            except (ValueError, TypeError):
                continue
            e["_complete"] = bool(res.get("complete"))
            episodes.append(e)
    return episodes, runs


def _value(e: dict[str, Any], name: str) -> float:
    v = e[name] if name in RECORD_NUMBERS else (e.get("metrics") or {}).get(name)
    return float("nan") if v is None else float(v)


def _number_names(episodes: list[dict[str, Any]]) -> list[str]:
    names = set(RECORD_NUMBERS)
    for e in episodes:
        names.update((e.get("metrics") or {}).keys())
    known = [n for n in LABELS if n in names]
    return known + sorted(names - set(known))


def _mean_std(values: list[float]) -> tuple[float, float]:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    if not vals:
        return float("nan"), float("nan")
    if len(vals) == 1:
        return vals[0], 0.0
    return statistics.mean(vals), statistics.stdev(vals)


def _order(key: tuple[str, str]) -> tuple[int, str, int]:
    """Sort key of a (method, condition) row: known methods and conditions first; rows that tie (e.g.
    the groups of one condition) keep the order their episodes were written in (stable sort)."""
    m, c = key
    mi = METHOD_ORDER.index(m) if m in METHOD_ORDER else len(METHOD_ORDER)
    base = c.split(" (", 1)[0]
    ci = CONDITIONS.index(base) if base in CONDITIONS else len(CONDITIONS)
    return (mi, m, ci)


def _periodic(e: dict[str, Any]) -> bool:
    return "train_episodes" in (e.get("extras") or {})


def _condition_label(e: dict[str, Any]) -> str:
    group = (e.get("extras") or {}).get("group")
    return str(e["condition"]) if group in (None, "") else f"{e['condition']} ({group})"


def summarize(episodes: list[dict[str, Any]]) -> list[SummaryRow]:
    """Per (method, condition) mean and spread over seeds of the evaluation records (module docstring)."""
    evals = [e for e in episodes if e.get("stage", "eval") == "eval" and not _periodic(e)]
    groups: dict[tuple[str, str], dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for e in evals:
        groups[(str(e["method"]), _condition_label(e))][int(e["seed"])].append(e)
    names = _number_names(evals)
    rows = []
    for key in sorted(groups, key=_order):
        per_seed = groups[key]
        rates = [statistics.mean(float(bool(e["success"])) for e in eps) for eps in per_seed.values()]
        s_mean, s_std = _mean_std(rates)
        metrics = {}
        for m in names:
            seed_means = []
            for eps in per_seed.values():
                v = [x for x in (_value(e, m) for e in eps) if not math.isnan(x)]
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


def summarize_periodic(episodes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The evaluation-during-training records per (method, condition, training episodes): ``seeds``,
    ``episodes``, ``success`` and ``return`` as (mean, sd) over the seeds' means (module docstring)."""
    groups: dict[tuple[str, str, int], dict[int, list[dict[str, Any]]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for e in episodes:
        if e.get("stage", "eval") == "eval" and _periodic(e):
            key = (str(e["method"]), str(e["condition"]), int(e["extras"]["train_episodes"]))
            groups[key][int(e["seed"])].append(e)
    rows = []
    for key in sorted(groups, key=lambda k: (_order((k[0], k[1])), k[1], k[2])):
        per_seed = groups[key]
        rows.append(
            {
                "method": key[0],
                "condition": key[1],
                "train_episodes": key[2],
                "seeds": len(per_seed),
                "episodes": sum(len(v) for v in per_seed.values()),
                "success": _mean_std(
                    [statistics.mean(float(bool(e["success"])) for e in v) for v in per_seed.values()]
                ),
                "return": _mean_std(
                    [statistics.mean(float(e["return"]) for e in v) for v in per_seed.values()]
                ),
            }
        )
    return rows


def periodic_markdown(rows: list[dict[str, Any]]) -> str:
    """The evaluation-during-training table (markdown); empty string for no rows."""
    if not rows:
        return ""
    lines = [
        "| method | condition | after training episodes | seeds | episodes "
        "| success (mean ± sd over seeds) | return |",
        "|" + "---|" * 7,
    ]
    for r in rows:
        m, sd = r["success"]
        rate = f"{100 * m:.1f}%" + (f" ± {100 * sd:.1f}" if r["seeds"] > 1 else "")
        lines.append(
            f"| {r['method']} | {r['condition']} | {r['train_episodes']} | {r['seeds']} | {r['episodes']} "
            f"| {rate} | {_fmt(r['return'], 3, r['seeds'])} |"
        )
    return "\n".join(lines) + "\n"


def training_runs(episodes: list[dict[str, Any]]) -> dict[str, dict[int, list[dict[str, Any]]]]:
    """The ``stage="train"`` records by method and seed, in the order they were written."""
    out: dict[str, dict[int, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for e in episodes:
        if e.get("stage") == "train":
            out[str(e["method"])][int(e["seed"])].append(e)
    return {m: dict(v) for m, v in out.items()}


def episodes_to_success(
    records: list[dict[str, Any]], window: int = SUCCESS_WINDOW, threshold: float = SUCCESS_THRESHOLD
) -> int | None:
    """Training episodes until the success criterion is first met, or None.

    The criterion: the success rate over the last ``window`` training episodes is ``>= threshold``
    (so at least ``window`` episodes are needed). ``records`` are one run's training records in order.

    :raises ValueError: ``window < 1`` or ``threshold`` outside (0, 1].
    """
    if window < 1 or not 0.0 < threshold <= 1.0:
        raise ValueError(f"need window >= 1 and threshold in (0, 1], got {window}, {threshold}")
    ok = [float(bool(e["success"])) for e in records]
    run = 0.0
    for i, v in enumerate(ok):
        run += v - (ok[i - window] if i >= window else 0.0)
        if i + 1 >= window and run / window >= threshold - 1e-12:
            return i + 1
    return None


def learning_curves(
    episodes: list[dict[str, Any]], key: str = "return", window: int = 1
) -> dict[str, tuple[list[int], list[list[float]]]]:
    """Per method: training-episode numbers ``1..N`` and one curve per seed of ``key`` (``"return"``,
    ``"success"`` or a metric), each a moving mean over ``window`` episodes (shorter at the start).
    Seeds with fewer episodes are NaN-padded to the longest."""
    out = {}
    for method, per_seed in training_runs(episodes).items():
        n = max(len(v) for v in per_seed.values())
        curves = []
        for _, recs in sorted(per_seed.items()):
            vals = [float(bool(e["success"])) if key == "success" else _value(e, key) for e in recs]
            sm = [statistics.mean(vals[max(0, i + 1 - window) : i + 1]) for i in range(len(vals))]
            curves.append(sm + [float("nan")] * (n - len(sm)))
        out[method] = (list(range(1, n + 1)), curves)
    return out


def summarize_training(
    episodes: list[dict[str, Any]], window: int = SUCCESS_WINDOW, threshold: float = SUCCESS_THRESHOLD
) -> list[TrainingRow]:
    """One :class:`TrainingRow` per method with training records."""
    rows = []
    for method, per_seed in sorted(training_runs(episodes).items(), key=lambda kv: _order((kv[0], ""))):
        lens = [len(v) for v in per_seed.values()]
        reached = [n for n in (episodes_to_success(v, window, threshold) for v in per_seed.values()) if n]
        final = [statistics.mean(float(bool(e["success"])) for e in v[-window:]) for v in per_seed.values()]
        final_ret = [statistics.mean(float(e["return"]) for e in v[-window:]) for v in per_seed.values()]
        rows.append(
            TrainingRow(
                method,
                len(per_seed),
                (min(lens), max(lens)),
                reached,
                _mean_std([float(n) for n in reached]),
                _mean_std(final),
                _mean_std(final_ret),
                window,
                threshold,
            )
        )
    return rows


def training_markdown(rows: list[TrainingRow]) -> str:
    """The training table (markdown); empty string for no rows."""
    if not rows:
        return ""
    w, t = rows[0].window, rows[0].threshold
    lines = [
        f"| method | seeds | training episodes | episodes to success (>= {100 * t:.0f}% of the last {w}) "
        f"| seeds that reached it | final success (last {w}) | final return (last {w}) |",
        "|" + "---|" * 7,
    ]
    for r in rows:
        ne = (
            f"{r.n_episodes[0]}"
            if r.n_episodes[0] == r.n_episodes[1]
            else f"{r.n_episodes[0]}-{r.n_episodes[1]}"
        )
        lines.append(
            f"| {r.method} | {r.n_seeds} | {ne} | {_fmt(r.to_success_mean_std, 1, len(r.to_success))} "
            f"| {len(r.to_success)}/{r.n_seeds} | {_fmt(r.final_success, 2, r.n_seeds)} "
            f"| {_fmt(r.final_return, 3, r.n_seeds)} |"
        )
    return "\n".join(lines) + "\n"


def _fmt(ms: tuple[float, float], digits: int = 3, n_seeds: int = 2) -> str:
    m, s = ms
    if math.isnan(m):
        return "-"
    if n_seeds < 2:  # no spread over seeds to show
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def _columns(rows: list[SummaryRow]) -> list[str]:
    """The numbers with at least one finite value in ``rows``, in :data:`LABELS` order, then sorted."""
    names: list[str] = []
    for r in rows:
        names += [m for m, (mean, _) in r.metrics.items() if not math.isnan(mean) and m not in names]
    known = [n for n in LABELS if n in names]
    return known + sorted(set(names) - set(known))


def to_markdown(rows: list[SummaryRow]) -> str:
    """The evaluation table (markdown): one column per number with a value in any row; the paper
    columns (seed 000 Tables 1-2) only when a row has a paper number."""
    cols = _columns(rows)
    heads = [LABELS.get(c, (c, 3))[0] for c in cols]
    papers = [paper_summary(r.method, r.condition) for r in rows]
    show_paper = any(v != "-" for p in papers for v in p.values())
    head = "| method | condition | seeds | episodes | success (mean ± sd over seeds) | " + " | ".join(heads)
    head += (
        (" | " if heads else "")
        + "failures |"
        + (" paper success | paper length [m] |" if show_paper else "")
    )
    lines = [head, "|" + "---|" * (6 + len(cols) + 2 * show_paper)]
    for r, p in zip(rows, papers, strict=True):
        fails = ", ".join(f"{k} {v}" for k, v in r.failures.items()) or "-"
        inc = f" ({r.incomplete_runs} incomplete)" if r.incomplete_runs else ""
        n = r.n_seeds
        rate = f"{100 * r.success_mean:.1f}%" + (f" ± {100 * r.success_std:.1f}" if n > 1 else "")
        nums = [
            _fmt(r.metrics.get(c, (float("nan"), float("nan"))), LABELS.get(c, (c, 3))[1], n) for c in cols
        ]
        lines.append(
            f"| {r.method} | {r.condition} | {n}{inc} | {r.n_episodes} | "
            f"{rate} ({r.n_success}/{r.n_episodes}) | "
            + "".join(f"{x} | " for x in nums)
            + f"{fails} |"
            + (f" {p['paper_success']} | {p['paper_length']} |" if show_paper else "")
        )
    return "\n".join(lines) + "\n"


def write_csv(rows: list[SummaryRow], path: str | Path) -> Path:
    """The table as CSV, numbers unformatted (one column per mean and per spread)."""
    path = Path(path)
    names = _columns(rows)
    cols = ["method", "condition", "n_seeds", "n_episodes", "n_success", "success_mean", "success_std"]
    for m in names:
        cols += [f"{m}_mean", f"{m}_std"]
    cols += ["failures", "paper_success", "paper_length"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            p = paper_summary(r.method, r.condition)
            vals: list[Any] = [r.method, r.condition, r.n_seeds, r.n_episodes, r.n_success]
            vals += [r.success_mean, r.success_std]
            for m in names:
                vals += list(r.metrics.get(m, (float("nan"), float("nan"))))
            vals += [
                ";".join(f"{k}:{v}" for k, v in r.failures.items()),
                p["paper_success"],
                p["paper_length"],
            ]
            w.writerow(vals)
    return path


def compare_dir(
    root: str | Path,
    out: str | Path | None = None,
    *,
    window: int = SUCCESS_WINDOW,
    threshold: float = SUCCESS_THRESHOLD,
) -> tuple[str, list[SummaryRow]]:
    """Aggregate ``root``; write ``comparison.md`` and ``comparison.csv`` into ``out`` (default root),
    and, when there are training records, the training table (in ``comparison.md``) and
    ``learning_curves.png``. Returns the markdown and the evaluation rows."""
    episodes, runs = collect_episodes(root)
    rows = summarize(episodes)
    md = to_markdown(rows) if rows else ""
    train_rows = summarize_training(episodes, window, threshold)
    if train_rows:
        md += ("\n" if md else "") + "Training\n\n" + training_markdown(train_rows)
    periodic_rows = summarize_periodic(episodes)
    if periodic_rows:
        md += ("\n" if md else "") + "Evaluation during training\n\n" + periodic_markdown(periodic_rows)
    out = Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    n_inc = sum(not r["complete"] for r in runs)
    seeds = sorted({r["seed"] for r in runs if r["seed"] is not None})
    note = (
        f"\n{len(runs)} runs read from `{root}` ({len(seeds)} seeds)"
        + (f", {n_inc} incomplete" if n_inc else "")
        + ".\n"
    )
    (out / "comparison.md").write_text(md + note)
    write_csv(rows, out / "comparison.csv")
    if train_rows:
        from lfd_torch.eval.plots import plot_learning_curves

        plot_learning_curves(episodes, out / "learning_curves.png", window=window, threshold=threshold)
    return md, rows
