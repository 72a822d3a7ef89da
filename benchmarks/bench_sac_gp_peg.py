"""Model-accelerated SAC on the peg-in-hole: where a training episode's wall time goes (env, GP refit,
real updates, imagined updates), against plain SAC with the same settings, in one process.

``PYTHONPATH=. python benchmarks/bench_sac_gp_peg.py --episodes 10 [--seed 0] [--out x.json]``: one
:class:`lfd_torch.rl.model_accelerated.SACGPAgent` run (defaults: Table 1, n = 4, lambda = 0.8, N = 3,
GP on the latest 400 transitions) and one :class:`lfd_torch.rl.sac.SACAgent` run of ``--episodes``
training episodes each, one torch thread, back to back. Prints the totals and the per-round means
(a round = the 50 real updates after one episode, with their 150 imagined ones) and the GP figures
per round (training points, L-BFGS evaluations, fit time).
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import time

import torch

from lfd_torch.eval.method import Budget
from lfd_torch.rl import SACAgent
from lfd_torch.rl.model_accelerated import SACGPAgent
from lfd_torch.sim.tasks import PegInHoleEnv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=str, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    out: dict = {}
    for name, cls in (("sac_gp", SACGPAgent), ("sac", SACAgent)):
        agent = cls({"progress": False}, seed=args.seed)
        t0 = time.perf_counter()
        recs = agent.learn(PegInHoleEnv, None, Budget(episodes=args.episodes))
        wall = time.perf_counter() - t0
        row = {
            "wall_s": wall,
            "episodes": len(recs),
            "env_steps": int(agent.model.num_timesteps),
            "successes": int(sum(r.success for r in recs)),
            "env_s": sum(t["env_s"] for t in agent.timing),
            "update_s (SB3 train calls)": sum(t["update_s"] for t in agent.timing),
            "update_rounds": sum(1 for t in agent.timing if t["update_s"] > 1e-3),
        }
        if name == "sac_gp":
            rl = agent.model.round_log
            for k in ("gp_fit_s", "real_update_s", "imagined_update_s"):
                row[k] = sum(r[k] for r in rl)
                row[f"{k} per round (median)"] = statistics.median(r[k] for r in rl)
            row["real_updates"], row["imagined_updates"] = (
                agent.model.n_real_updates,
                agent.model.n_imagined_updates,
            )
            row["model_steps per round"] = rl[-1]["model_steps"]
            row["rounds"] = [
                {
                    k: r[k]
                    for k in (
                        "round",
                        "gp_n_train",
                        "gp_evaluations",
                        "gp_fit_s",
                        "real_update_s",
                        "imagined_update_s",
                        "gp_lml",
                    )
                }
                for r in rl
            ]
        out[name] = row
        print(name, json.dumps({k: v for k, v in row.items() if k != "rounds"}, indent=1), flush=True)
    g, p = out["sac_gp"], out["sac"]
    out["ratios"] = {
        "sac_gp update time / sac update time": g["update_s (SB3 train calls)"]
        / max(p["update_s (SB3 train calls)"], 1e-9),
        "sac_gp wall / sac wall": g["wall_s"] / p["wall_s"],
    }
    print(json.dumps(out["ratios"], indent=1))
    for r in g["rounds"]:
        print(r)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
