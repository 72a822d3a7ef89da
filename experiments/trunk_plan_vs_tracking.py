"""Trunk experiment 1: does a miss of the 1 cm goal come from the plan or from the trunk's tracking?

Re-runs one job (method, seed) of ``experiment=trunk_point_to_point`` into ``/tmp`` and records, per
episode, the plan's end error (the integrated eq. 1-2 reference at its last point against the goal
position) beside the executed final error; checks that the re-run's records equal the committed
``results/trunk_point_to_point/<method>/seed_<seed>/results.json``. Writes
``results/trunk_point_to_point/plan_vs_tracking/<method>_seed<seed>.json``.

Usage: ``.venv/bin/python experiments/trunk_plan_vs_tracking.py trunk_tangent 0`` (~3 min).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

import lfd_torch.eval  # noqa: F401  (registers the conditions)
from lfd_torch.eval.pipeline import run_experiment
from lfd_torch.policies import attractor

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("method")
    ap.add_argument("seed", type=int)
    args = ap.parse_args()

    plan_end_errors: list[float] = []
    original_reset = attractor.TrunkAttractorPolicy.reset

    def reset(self, context):  # noqa: ANN001 - the Method hook's signature
        original_reset(self, context)
        goal = np.asarray(context.env.goal_pose[0])
        plan_end_errors.append(float(np.linalg.norm(self._plan["p"][-1] - goal)))

    attractor.TrunkAttractorPolicy.reset = reset
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        cfg = compose(
            "config",
            overrides=[
                "experiment=trunk_point_to_point",
                f"method={args.method}",
                f"seed={args.seed}",
                "eval.progress=false",
                "eval.plot_episodes=0",
            ],
        )
    out = Path(f"/tmp/trunk_plan_vs_tracking_{args.method}_{args.seed}")
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    run_experiment(cfg, out)

    episodes = json.loads((out / "results.json").read_text())["episodes"]
    committed = json.loads(
        (ROOT / f"results/trunk_point_to_point/{args.method}/seed_{args.seed}/results.json").read_text()
    )["episodes"]
    same = len(episodes) == len(committed) and all(
        a["metrics"]["final_position_error"] == b["metrics"]["final_position_error"]
        for a, b in zip(episodes, committed, strict=True)
    )
    rows = [
        {
            "condition": e["condition"],
            "plan_end_error": pe,
            "final_position_error": e["metrics"]["final_position_error"],
            "success": e["failure_reason"] == "none",
        }
        for e, pe in zip(episodes, plan_end_errors, strict=True)
    ]
    dest = ROOT / "results/trunk_point_to_point/plan_vs_tracking"
    dest.mkdir(exist_ok=True)
    report = {"method": args.method, "seed": args.seed, "records_equal_committed": same, "episodes": rows}
    (dest / f"{args.method}_seed{args.seed}.json").write_text(json.dumps(report, indent=1))

    fails = [r for r in rows if not r["success"]]
    plan = np.array([r["plan_end_error"] for r in rows])
    print(f"{args.method} seed {args.seed}: records equal the committed ones: {same}; {len(rows)} episodes")
    print(f"  plan end error: median {np.median(plan):.4f} m, > 1 cm in {(plan > 0.01).sum()}/{len(rows)}")
    if fails:
        fp = np.array([r["plan_end_error"] for r in fails])
        fe = np.array([r["final_position_error"] for r in fails])
        print(
            f"  {len(fails)} failures: plan end > 1 cm in {(fp > 0.01).sum()}; "
            f"median plan end {np.median(fp):.4f} m, executed {np.median(fe):.4f} m"
        )


if __name__ == "__main__":
    main()
