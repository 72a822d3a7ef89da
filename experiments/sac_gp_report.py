"""Seed 003's efficiency and angular-error tables (Fig. 6-7, Table 2) from the ``results.json`` files of
the ``sac_gp_peg`` jobs, with the ``sac_peg`` study's plain SAC / impedance jobs beside them.

    python experiments/sac_gp_report.py results/sac_gp_peg results/sac_peg --out results/sac_gp_peg \\
        --fig docs/images/sac_gp_peg_critic_losses.png

Reads every ``<root>/<method>/seed_<s>/results.json`` below the given roots (the first root wins for a
(method, seed) found twice; each row says which study it came from) and writes ``report.md`` /
``report.json`` into ``--out``:

* **Training efficiency** per (method, seed): episodes to the criterion of the configs (training
  success rate >= 0.9 over a 10-episode window; the last episode of the first such window:
  :func:`lfd_torch.eval.compare.episodes_to_success`), success over the last 10 training episodes,
  periodic evaluation successes; mean and spread over the seeds that reached it.
* **Critic losses** (Fig. 7): the per-round means of the Q1 / Q2 losses the jobs store
  (``sac_update_rounds``: one value per 50 real gradient steps), the first real gradient step at which
  the round's mean Q1 loss is <= 0.01 (paper: 600 with model acceleration, 2000 without) and the losses
  at 600 / 2000 / the last step; ``--fig`` draws them (mean and min-max band over seeds, log scale).
* **Table 2**: final-evaluation successes per initial angular error and method.
* **Wall time** of each job (``timing``: learn incl. periodic evaluation, final evaluation, total).
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from lfd_torch.eval.compare import episodes_to_success

LOSS_TARGET = 0.01  # seed 003 sec. 5.2: "the loss values are reduced to 0.01"
PAPER_STEPS = {"sac_gp": 600, "sac": 2000}
PAPER_EPISODES = {"sac_gp": 65, "sac": 95}


def load_runs(roots: list[Path]) -> dict[tuple[str, int], dict[str, Any]]:
    """``{(method, seed): {"study": root name, "path", "res": results.json}}`` over the roots."""
    runs: dict[tuple[str, int], dict[str, Any]] = {}
    for root in roots:
        for f in sorted(root.glob("*/seed_*/results.json")):
            res = json.loads(f.read_text())
            key = (str(res["method"]), int(res["seed"]))
            if key not in runs:
                runs[key] = {"study": root.name, "path": str(f), "res": res}
    return runs


def _ms(x: list[float]) -> str:
    if not x:
        return "-"
    if len(x) == 1:
        return f"{x[0]:.3g}"
    return f"{statistics.mean(x):.3g} ± {statistics.stdev(x):.2g}"


def training_row(res: dict[str, Any]) -> dict[str, Any]:
    """Episodes to criterion, final training success, periodic evaluation successes of one job."""
    train = [e for e in res["episodes"] if e["stage"] == "train"]
    periodic: dict[int, list[bool]] = defaultdict(list)
    for e in res["episodes"]:
        if e["stage"] == "eval" and str(e["condition"]).endswith("@training"):
            periodic[int(e["extras"]["train_episodes"])].append(bool(e["success"]))
    last10 = train[-10:]
    return {
        "episodes": len(train),
        "episodes_to_criterion": episodes_to_success(train),
        "success_last10": sum(bool(e["success"]) for e in last10) / max(len(last10), 1),
        "training_successes": sum(bool(e["success"]) for e in train),
        "outcomes": "".join(
            "S" if e["success"] else {"left_workspace": "L", "timeout": "T"}.get(e["failure_reason"], "E")
            for e in train
        ),
        "periodic": {n: f"{sum(v)}/{len(v)}" for n, v in sorted(periodic.items())},
    }


def critic_row(res: dict[str, Any]) -> dict[str, Any]:
    """The per-round Q1 / Q2 losses against real gradient steps and when they first reach 0.01."""
    ext = res["extensions"]["method"]
    rounds = ext["sac_update_rounds"]
    g = int(ext["sac_config"]["gradient_steps"])
    q1, q2 = np.asarray(rounds["q1_loss"]), np.asarray(rounds["q2_loss"])
    steps = g * np.arange(1, len(q1) + 1)
    hit = np.flatnonzero(q1 <= LOSS_TARGET)

    def at(s: int) -> float | None:
        i = np.searchsorted(steps, s)
        return float(q1[i]) if i < len(q1) else None

    return {
        "steps": steps.tolist(),
        "q1": q1.tolist(),
        "q2": q2.tolist(),
        "first_step_q1_le_0.01": int(steps[hit[0]]) if len(hit) else None,
        "q1_at_600": at(600),
        "q1_at_2000": at(2000),
        "q1_last": float(q1[-1]) if len(q1) else None,
        "q1_min": float(q1.min()) if len(q1) else None,
    }


def angle_table(runs: dict[tuple[str, int], dict[str, Any]]) -> dict[str, dict[float, list[int]]]:
    """``{method: {angle: [successes, episodes]}}`` of the final ``angular_error`` evaluation."""
    out: dict[str, dict[float, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for (method, _), run in runs.items():
        for e in run["res"]["episodes"]:
            if e["stage"] == "eval" and e["condition"] == "angular_error":
                cell = out[method][float(e["extras"]["angle_deg"])]
                cell[0] += int(bool(e["success"]))
                cell[1] += 1
    return out


def plot_critic(rows: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Fig. 7 style: per method the per-round mean Q1 / Q2 loss against real gradient steps (mean over
    seeds, min-max band), log scale, with the 0.01 line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for c, (method, rs) in enumerate(sorted(rows.items())):
        n = min(len(r["steps"]) for r in rs)
        x = np.asarray(rs[0]["steps"][:n])
        for ax, key in zip(axes, ("q1", "q2"), strict=True):
            y = np.asarray([r[key][:n] for r in rs])
            ax.plot(x, y.mean(0), color=f"C{c}", lw=1.5, label=f"{method} ({len(rs)} seeds)")
            if len(rs) > 1:
                ax.fill_between(x, y.min(0), y.max(0), color=f"C{c}", alpha=0.2)
    for ax, name in zip(axes, ("Q1", "Q2"), strict=True):
        ax.axhline(LOSS_TARGET, color="k", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.set_xlabel("real gradient step (mean per 50-step round)")
        ax.set_title(f"{name} loss")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("MSE to the target")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(roots: list[Path]) -> tuple[str, dict[str, Any]]:
    """The markdown report and its JSON (see the module docstring)."""
    runs = load_runs(roots)
    data: dict[str, Any] = {"runs": {}}
    lines = ["## Training efficiency (criterion: training success >= 0.9 over a 10-episode window)", ""]
    lines += [
        "| method | seed | study | episodes to criterion | success, last 10 | training successes | "
        "periodic eval (after n episodes: successes) |",
        "|---|---:|---|---:|---:|---:|---|",
    ]
    per_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    crit: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for (method, seed), run in sorted(runs.items()):
        res = run["res"]
        if not any(e["stage"] == "train" for e in res["episodes"]):
            continue
        t = training_row(res)
        per_method[method].append(t)
        c = critic_row(res)
        crit[method].append(c)
        per = ", ".join(f"{n}: {v}" for n, v in t["periodic"].items())
        lines.append(
            f"| {method} | {seed} | {run['study']} | {t['episodes_to_criterion'] or 'not reached'} | "
            f"{t['success_last10']:.1f} | {t['training_successes']}/{t['episodes']} | {per} |"
        )
        data["runs"][f"{method}/seed_{seed}"] = {
            "study": run["study"],
            "training": t,
            "critic": {k: v for k, v in c.items() if k not in ("steps", "q1", "q2")},
            "timing": res.get("timing"),
            "provenance": res.get("provenance"),
        }
    lines += [
        "",
        "| method | seeds | reached | episodes to criterion (mean ± sd of those that reached it) | "
        "paper | success, last 10 (mean ± sd) |",
        "|---|---:|---:|---|---:|---|",
    ]
    for method, ts in sorted(per_method.items()):
        reached = [float(t["episodes_to_criterion"]) for t in ts if t["episodes_to_criterion"]]
        lines.append(
            f"| {method} | {len(ts)} | {len(reached)}/{len(ts)} | {_ms(reached)} | "
            f"{PAPER_EPISODES.get(method, '-')} | {_ms([t['success_last10'] for t in ts])} |"
        )
    lines += ["", "## Critic losses (Fig. 7; per-round means of the Q1 loss)", ""]
    lines += [
        "| method | seed | first real step with Q1 loss <= 0.01 | paper | Q1 at 600 | Q1 at 2000 | "
        "Q1 min | Q1 last |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    f = lambda v: "-" if v is None else f"{v:.3g}"  # noqa: E731
    for method, seed in sorted(runs):
        key = f"{method}/seed_{seed}"
        if key not in data["runs"]:
            continue
        c = data["runs"][key]["critic"]
        lines.append(
            f"| {method} | {seed} | {c['first_step_q1_le_0.01'] or 'never'} | "
            f"{PAPER_STEPS.get(method, '-')} | "
            f"{f(c['q1_at_600'])} | {f(c['q1_at_2000'])} | {f(c['q1_min'])} | {f(c['q1_last'])} |"
        )
    tab = angle_table(runs)
    angles = sorted({a for m in tab.values() for a in m})
    lines += ["", "## Table 2: success against the initial angular error (final evaluation)", ""]
    lines += [
        "| method | seeds | " + " | ".join(f"{a:g} deg" for a in angles) + " |",
        "|---|---:|" + "---:|" * len(angles),
    ]
    data["table2"] = {}
    for method in sorted(tab):
        seeds = sorted(s for (m, s) in runs if m == method)
        cells = [tab[method].get(a) for a in angles]
        lines.append(
            f"| {method} | {len(seeds)} ({','.join(map(str, seeds))}) | "
            + " | ".join("-" if c is None else f"{c[0]}/{c[1]}" for c in cells)
            + " |"
        )
        data["table2"][method] = {f"{a:g}": tab[method].get(a) for a in angles}
    lines += [
        "",
        "## Wall time per job [s]",
        "",
        "| method | seed | study | learn (incl. periodic eval) | "
        "periodic eval | final evaluation | total | started | commit |",
        "|---|---:|---|---:|---:|---:|---:|---|---|",
    ]
    for (method, seed), run in sorted(runs.items()):
        tm, pv = run["res"].get("timing") or {}, run["res"].get("provenance") or {}
        g = lambda k: f"{tm[k]:.0f}" if k in tm else "-"  # noqa: E731, B023
        lines.append(
            f"| {method} | {seed} | {run['study']} | {g('learn_s')} | {g('periodic_eval_s')} | "
            f"{g('rollout_s')} | "
            f"{g('total_s')} | {pv.get('started_at', '-')} | {str(pv.get('git_revision', '-'))[:7]}"
            f"{' (dirty)' if pv.get('git_dirty') else ''} |"
        )
    data["critic_curves"] = crit
    return "\n".join(lines) + "\n", data


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("roots", type=Path, nargs="+", help="study folders (<method>/seed_<s>/results.json)")
    p.add_argument("--out", type=Path, required=True, help="folder for report.md / report.json")
    p.add_argument("--fig", type=Path, default=None, help="Fig. 7 plot of the critic losses")
    args = p.parse_args()
    md, data = report(args.roots)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text(md)
    crit = data.pop("critic_curves")
    (args.out / "report.json").write_text(json.dumps(data, indent=1))
    if args.fig is not None:
        plot_critic({m: rs for m, rs in crit.items() if m in ("sac", "sac_gp")}, args.fig)
    print(md)


if __name__ == "__main__":
    main()
