"""The corrections experiment's report: corrections until success over demonstration sets.

From the ordered training records (``stage="train"``) of every run (one per method and demonstration
set) under a sweep directory:

* **corrections until success** of a set: ``k`` of the first training episode that succeeded, ``k``
  = the corrections in its model (``metrics.corrections_used``; re-demonstrations for the
  re-demonstration baseline); None when no episode did within the budget;
* **success after k**: the fraction of sets whose first success came after at most ``k`` corrections
  (k = 0 is the fitted GMR as it is);
* the uncorrected model's collision rate (episode 0), the operator's effort (corrections, wrong
  corrections; demonstrated points added by re-demonstration), and the final model's evaluation
  success (mean +- sd over sets), with the operator parameters of the runs beside the numbers.

``python experiments/corrections_report.py <sweep dir>`` (and the experiment's Hydra callback) writes
``corrections_report.md``, ``corrections_report.json`` and ``corrections_until_success.png`` there.
"""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

__all__ = ["corrections_summary", "corrections_report", "CorrectionsReportOnMultirunEnd"]


def _load(root: Path) -> list[dict[str, Any]]:
    from lfd_torch.eval.results import load_results

    out = []
    for p in sorted(root.rglob("results.json")):
        try:
            r = load_results(p)
        except (ValueError, OSError):
            continue
        if r.get("complete"):
            out.append(r)
    return out


def _ms(v: list[float]) -> tuple[float, float]:
    if not v:
        return float("nan"), float("nan")
    return statistics.mean(v), (statistics.stdev(v) if len(v) > 1 else 0.0)


def corrections_summary(root: str | Path, max_k: int | None = None) -> dict[str, Any]:
    """Per method: ``sets``, ``corrections_until_success`` (per set, None = never), ``success_after_k``,
    ``first_collision_rate``, ``mean_corrections``, ``wrong_corrections``, ``added_points``,
    ``eval_success`` (mean, sd), ``operator`` (the runs' operator parameters)."""
    runs = _load(Path(root))
    per: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        per[str(r["method"])].append(r)
    methods: dict[str, Any] = {}
    for name, rs in sorted(per.items()):
        until, first_col, n_corr, wrong, added, ev_succ = [], [], [], [], [], []
        operator = None
        for r in sorted(rs, key=lambda r: int(r["seed"])):
            train = [e for e in r["episodes"] if e.get("stage") == "train"]
            evals = [e for e in r["episodes"] if e.get("stage", "eval") == "eval"]
            params = r.get("config", {}).get("method", {}).get("params", {})
            operator = params.get("operator", operator)
            if not train:
                continue
            key = (
                "redemonstrations_used" if params.get("strategy") == "redemonstration" else "corrections_used"
            )
            first = next((e for e in train if e["success"]), None)
            until.append(None if first is None else int(round(float(first["metrics"].get(key, 0.0)))))
            first_col.append(float(train[0]["failure_reason"] == "unexpected_collision"))
            n_corr.append(float(train[-1]["metrics"].get(key, 0.0)))
            wrong.append(float(sum(e["metrics"].get("operator_wrong", 0.0) for e in train)))
            pts = [float(e["metrics"].get("demonstrated_points", 0.0)) for e in train]
            added.append(pts[-1] - pts[0])
            if evals:
                ev_succ.append(statistics.mean(float(bool(e["success"])) for e in evals))
        kmax = max([k for k in until if k is not None] + [0]) if max_k is None else max_k
        n = len(until)
        after = [
            sum(1 for k in until if k is not None and k <= j) / n if n else float("nan")
            for j in range(kmax + 1)
        ]
        methods[name] = {
            "sets": n,
            "corrections_until_success": until,
            "success_after_k": after,
            "never": sum(1 for k in until if k is None),
            "first_collision_rate": statistics.mean(first_col) if first_col else float("nan"),
            "mean_corrections": _ms(n_corr),
            "wrong_corrections": sum(wrong),
            "added_points": _ms(added),
            "eval_success": _ms(ev_succ),
            "operator": operator,
        }
    return {"root": str(root), "methods": methods}


def _fmt(v: tuple[float, float], digits: int = 2) -> str:
    return f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"


def corrections_report(root: str | Path) -> str:
    """Write ``corrections_report.md`` / ``.json`` and ``corrections_until_success.png`` into ``root``;
    returns the markdown."""
    from lfd_torch.policies.corrections_plots import plot_corrections_until_success

    root = Path(root)
    s = corrections_summary(root)
    kmax = max((len(m["success_after_k"]) for m in s["methods"].values()), default=1)
    lines = [
        "| method | sets | uncorrected collision rate | corrections (re-demos) until success: distribution | "
        + " | ".join(f"success after <= {k}" for k in range(kmax))
        + " | never | corrections used | wrong corrections | demonstrated points added"
        + " | eval success (mean ± sd) |",
        "|" + "---|" * (9 + kmax),
    ]
    for name, m in s["methods"].items():
        hist = defaultdict(int)
        for k in m["corrections_until_success"]:
            hist["never" if k is None else k] += 1
        dist = ", ".join(
            f"{k}: {v}" for k, v in sorted(hist.items(), key=lambda kv: (isinstance(kv[0], str), kv[0]))
        )
        after = list(m["success_after_k"]) + [
            m["success_after_k"][-1] if m["success_after_k"] else float("nan")
        ] * (kmax - len(m["success_after_k"]))
        lines.append(
            f"| {name} | {m['sets']} | {m['first_collision_rate']:.2f} | {dist} | "
            + " | ".join(f"{a:.2f}" for a in after)
            + f" | {m['never']} | {_fmt(m['mean_corrections'])} | {m['wrong_corrections']:.0f} | "
            f"{_fmt(m['added_points'], 0)} | {_fmt(m['eval_success'])} |"
        )
    ops = {json.dumps(m["operator"], sort_keys=True) for m in s["methods"].values() if m["operator"]}
    if ops:
        lines.append("")
        lines.append("operator parameters of these runs: " + "; ".join(sorted(ops)))
    md = "\n".join(lines) + "\n"
    (root / "corrections_report.md").write_text(md)
    (root / "corrections_report.json").write_text(json.dumps(s, indent=1))
    if s["methods"]:
        plot_corrections_until_success(s, root / "corrections_until_success.png")
    return md


class CorrectionsReportOnMultirunEnd(Callback):
    """Hydra callback: :func:`corrections_report` of ``hydra.sweep.dir`` when a multirun ends."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(str(config.hydra.sweep.dir))
        if sweep.exists():
            print(f"corrections report of {sweep}:\n{corrections_report(sweep)}", flush=True)
