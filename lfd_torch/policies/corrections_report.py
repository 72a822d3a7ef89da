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

__all__ = [
    "corrections_summary",
    "corrections_report",
    "CorrectionsReportOnMultirunEnd",
    "SENSITIVITY_PARAMETERS",
    "sensitivity_summary",
    "sensitivity_report",
    "SensitivityReportOnMultirunEnd",
]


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


def _run_stats(r: dict[str, Any]) -> dict[str, Any] | None:
    """One run's numbers from its ordered records (None: no training records): ``seed``, ``params``
    (``method.params``), ``until`` (corrections / re-demonstrations until the first success, None =
    never), ``first_collided``, ``corrections`` (in the final model), ``wrong``, ``added_points``,
    ``eval`` (successes, episodes) and ``bic_k`` (K of the fitted GMM)."""
    train = [e for e in r["episodes"] if e.get("stage") == "train"]
    evals = [e for e in r["episodes"] if e.get("stage", "eval") == "eval"]
    params = r.get("config", {}).get("method", {}).get("params", {})
    if not train:
        return None
    key = "redemonstrations_used" if params.get("strategy") == "redemonstration" else "corrections_used"
    first = next((e for e in train if e["success"]), None)
    pts = [float(e["metrics"].get("demonstrated_points", 0.0)) for e in train]
    bic_k = train[0]["metrics"].get("bic_k")
    return {
        "seed": int(r["seed"]),
        "params": params,
        "until": None if first is None else int(round(float(first["metrics"].get(key, 0.0)))),
        "first_collided": train[0]["failure_reason"] == "unexpected_collision",
        "corrections": float(train[-1]["metrics"].get(key, 0.0)),
        "wrong": float(sum(e["metrics"].get("operator_wrong", 0.0) for e in train)),
        "added_points": pts[-1] - pts[0],
        "eval": (sum(int(bool(e["success"])) for e in evals), len(evals)),
        "bic_k": None if bic_k is None else int(round(float(bic_k))),
    }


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
            params = r.get("config", {}).get("method", {}).get("params", {})
            operator = params.get("operator", operator)
            st = _run_stats(r)
            if st is None:
                continue
            until.append(st["until"])
            first_col.append(float(st["first_collided"]))
            n_corr.append(st["corrections"])
            wrong.append(st["wrong"])
            added.append(st["added_points"])
            if st["eval"][1]:
                ev_succ.append(st["eval"][0] / st["eval"][1])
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


#: the sensitivity study's parameters (``experiment=corrections_sensitivity``) and the
#: ``method.params`` keys (dotted) each one changes; a variant's parameter is the one whose keys hold
#: every key in which the variant's recorded ``method.params`` differ from the reference's
SENSITIVITY_PARAMETERS: dict[str, tuple[str, ...]] = {
    "alpha": ("alpha",),
    "Sigma_x reading": ("sigma_x_form",),
    "Sigma_y": ("sigma_y",),
    "operator noise": ("operator.noise_position", "operator.noise_yaw_deg", "operator.noise_joint"),
    "operator bias": ("operator.bias",),
    "operator error rate": ("operator.error_rate",),
    "K": ("k",),
    "train_seed (the draws)": ("train_seed",),
}


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _settings(params: dict[str, Any]) -> dict[str, str]:
    """The run's model and operator settings as short strings (written beside every number)."""
    op = params.get("operator") or {}
    k = params.get("k")
    model = (
        f"alpha {params.get('alpha')}, sigma_x {params.get('sigma_x_form')}, "
        f"Sigma_y {params.get('sigma_y') if params.get('sigma_y') is not None else 'null'}, "
        f"K {'BIC' if k is None else k}"
    )
    operator = (
        f"bias {op.get('bias')}, noise {1e3 * float(op.get('noise_position', float('nan'))):g} mm / "
        f"{float(op.get('noise_yaw_deg', float('nan'))):g} deg / "
        f"{1e3 * float(op.get('noise_joint', float('nan'))):g} mrad, error rate {op.get('error_rate')}"
    )
    return {"model": model, "operator": operator}


def _after(until: list[int | None], k: int) -> float:
    """Fraction of sets whose first success came after at most ``k`` corrections (None = never)."""
    return sum(1 for u in until if u is not None and u <= k) / len(until) if until else float("nan")


def sensitivity_summary(root: str | Path, reference: str = "corrections_std") -> dict[str, Any]:
    """One-parameter-at-a-time sensitivity of the corrections method from the runs under ``root``.

    Every method other than ``reference`` is a variant: its recorded ``method.params`` (``name``
    aside; a key left out has :class:`~lfd_torch.policies.corrections.CorrectionPolicyConfig`'s
    default) must differ from the reference runs' in the keys of exactly one entry of
    :data:`SENSITIVITY_PARAMETERS`. Per parameter, the reference and its variants are compared over
    the demonstration sets (seeds) that all of them have, in rows of ascending value (null first).
    Per variant: ``value`` (the changed keys),
    ``sets``, ``seeds``, ``uncorrected_collided`` (sets whose episode 0 collided),
    ``corrections_until_success`` (per set, None = never) with ``mean_sd`` over the sets that
    succeeded and ``never``, ``success_after_1`` / ``success_after_2`` (fractions of sets),
    ``eval_success`` (successes, episodes), ``corrections`` (used in the final models, summed),
    ``wrong_corrections`` (summed), ``bic_k`` (per set) and ``settings`` (model and operator).

    :raises ValueError: no complete run of ``reference``, reference runs whose settings differ, or a
        variant that changes keys of no parameter or of several.
    """
    runs = _load(Path(root))
    per: dict[str, dict[int, dict[str, Any]]] = defaultdict(dict)
    for r in runs:
        st = _run_stats(r)
        if st is not None:
            per[str(r["method"])][st["seed"]] = st
    if reference not in per:
        raise ValueError(
            f"sensitivity_summary: no complete run of the reference method {reference!r} under {root}"
        )

    from dataclasses import asdict

    from lfd_torch.policies.corrections import CorrectionPolicyConfig

    defaults = _flat(asdict(CorrectionPolicyConfig()))

    def flat(st: dict[str, Any]) -> dict[str, Any]:
        # a key the run's config left out has the policy config's default
        f = {**defaults, **_flat(st["params"])}
        f.pop("name", None)
        return json.loads(json.dumps(f))  # as recorded: tuples as lists

    ref_flats = {json.dumps(flat(st), sort_keys=True) for st in per[reference].values()}
    if len(ref_flats) != 1:
        raise ValueError(f"sensitivity_summary: the runs of {reference!r} have different settings")
    ref = json.loads(ref_flats.pop())
    groups: dict[str, list[tuple[str, dict[str, Any]]]] = defaultdict(list)
    for name in sorted(per):
        if name == reference:
            continue
        f = flat(next(iter(per[name].values())))
        changed = sorted(k for k in set(f) | set(ref) if f.get(k) != ref.get(k))
        match = [p for p, keys in SENSITIVITY_PARAMETERS.items() if changed and set(changed) <= set(keys)]
        if len(match) != 1:
            raise ValueError(
                f"sensitivity_summary: method {name!r} changes {changed or 'nothing'} against {reference!r}; "
                f"a variant must change the keys of exactly one of {dict(SENSITIVITY_PARAMETERS)}"
            )
        groups[match[0]].append((name, {k: f.get(k) for k in SENSITIVITY_PARAMETERS[match[0]]}))
    out: dict[str, Any] = {"root": str(root), "reference": reference, "parameters": {}}
    for param in SENSITIVITY_PARAMETERS:
        if param not in groups:
            continue
        keys = SENSITIVITY_PARAMETERS[param]
        members = [(reference, {k: ref.get(k) for k in keys})] + groups[param]
        seeds = sorted(set.intersection(*(set(per[n]) for n, _ in members)))
        rows = []
        for name, value in members:
            sts = [per[name][s] for s in seeds]
            until = [st["until"] for st in sts]
            done = [float(k) for k in until if k is not None]
            n = len(sts)
            rows.append(
                {
                    "method": name,
                    "value": value,
                    "sets": n,
                    "seeds": seeds,
                    "uncorrected_collided": sum(int(st["first_collided"]) for st in sts),
                    "corrections_until_success": until,
                    "mean_sd": _ms(done),
                    "never": sum(1 for k in until if k is None),
                    "success_after_1": _after(until, 1),
                    "success_after_2": _after(until, 2),
                    "eval_success": (sum(st["eval"][0] for st in sts), sum(st["eval"][1] for st in sts)),
                    "corrections": sum(st["corrections"] for st in sts),
                    "wrong_corrections": sum(st["wrong"] for st in sts),
                    "bic_k": [st["bic_k"] for st in sts],
                    "settings": _settings(sts[0]["params"]) if sts else {},
                }
            )
        out["parameters"][param] = sorted(rows, key=_value_order)
    return out


#: how a null value of a ``method.params`` key reads in the tables
_NULL_LABELS = {"k": "BIC", "sigma_y": "null (responsible component)"}


def _value_label(value: dict[str, Any]) -> str:
    """A variant's value: the changed key's value, several keys' values joined by " / "."""
    return " / ".join(
        _NULL_LABELS.get(k, "null") if v is None else f"{v:g}" if isinstance(v, float) else str(v)
        for k, v in value.items()
    )


def _value_order(row: dict[str, Any]) -> tuple:
    """Rows by value: null first, then ascending (the first key decides)."""
    v = next(iter(row["value"].values()), None)
    return (v is not None, v if isinstance(v, (int, float)) else str(v))


def _k_range(ks: list[int | None]) -> str:
    vals = [k for k in ks if k is not None]
    if not vals:
        return "-"
    return str(vals[0]) if min(vals) == max(vals) else f"{min(vals)}-{max(vals)}"


def sensitivity_report(root: str | Path, reference: str = "corrections_std") -> str:
    """Write ``sensitivity_report.md`` / ``.json`` and ``sensitivity.png`` (one panel per parameter)
    into ``root`` from :func:`sensitivity_summary`; returns the markdown."""
    from lfd_torch.policies.corrections_plots import plot_sensitivity

    root = Path(root)
    s = sensitivity_summary(root, reference=reference)
    lines = [f"Sensitivity of the corrections method, one parameter at a time around {reference!r}.", ""]
    for param, rows in s["parameters"].items():
        lines += [
            f"### {param}",
            "",
            f"value: {' / '.join(f'method.params.{k}' for k in SENSITIVITY_PARAMETERS[param])}",
            "",
            "| value | method | sets | uncorrected collided | corrections until success (mean ± sd; never) | "
            "per set | success after <= 1 | success after <= 2 | eval success | corrections used | "
            "wrong corrections | K | model | operator |",
            "|" + "---|" * 14,
        ]
        for row in rows:
            m, sd = row["mean_sd"]
            until = "-" if row["sets"] == row["never"] else f"{m:.2f} ± {sd:.2f}"
            per_set = ", ".join("never" if k is None else str(k) for k in row["corrections_until_success"])
            ok, n_ev = row["eval_success"]
            lines.append(
                f"| {_value_label(row['value'])} | {row['method']} | {row['sets']} | "
                f"{row['uncorrected_collided']} | {until}; never {row['never']} | {per_set} | "
                f"{row['success_after_1']:.2f} | {row['success_after_2']:.2f} | {ok}/{n_ev} | "
                f"{row['corrections']:.0f} | {row['wrong_corrections']:.0f} | {_k_range(row['bic_k'])} | "
                f"{row['settings'].get('model', '')} | {row['settings'].get('operator', '')} |"
            )
        seeds = rows[0]["seeds"] if rows else []
        lines += ["", f"sets (seeds): {', '.join(map(str, seeds))}", ""]
    md = "\n".join(lines)
    (root / "sensitivity_report.md").write_text(md)
    (root / "sensitivity_report.json").write_text(json.dumps(s, indent=1))
    if s["parameters"]:
        plot_sensitivity(s, root / "sensitivity.png")
    return md


class SensitivityReportOnMultirunEnd(Callback):
    """Hydra callback: :func:`sensitivity_report` of ``hydra.sweep.dir`` when a multirun ends."""

    def __init__(self, reference: str = "corrections_std") -> None:
        self.reference = reference

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(str(config.hydra.sweep.dir))
        if sweep.exists():
            print(f"sensitivity report of {sweep}:\n{sensitivity_report(sweep, self.reference)}", flush=True)


class CorrectionsReportOnMultirunEnd(Callback):
    """Hydra callback: :func:`corrections_report` of ``hydra.sweep.dir`` when a multirun ends."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(str(config.hydra.sweep.dir))
        if sweep.exists():
            print(f"corrections report of {sweep}:\n{corrections_report(sweep)}", flush=True)
