"""SAC on the peg-in-hole: where a training episode's wall time goes; impedance baseline vs clearance.

``python benchmarks/bench_sac_peg.py sac --episodes 10``: one SAC training run with seed 003 Table 1
settings (:class:`lfd_torch.rl.sac.SACConfig` defaults: 50 gradient steps after each episode, batch 64)
on ``lfd_torch/PegInHole-v0``, one torch thread; prints per-episode and total wall time split into env
steps / policy inference / SB3 bookkeeping + logging / gradient updates / evaluation / checkpoint
(from :attr:`lfd_torch.rl.sac.SACAgent.timing`), the success rate and the failure reasons.

``python benchmarks/bench_sac_peg.py clearance --trials 3``: seed 003's pure impedance baseline
(``f_d = [0, 0, 25, 0, 0]``) at the default 0.1 mm and the paper's 0.02 mm diametral clearance, initial
angular errors 0-6 deg (random lateral error within +-0.1 mm, random tilt axis), success / depth / time.

Both write a JSON next to ``--out`` (default: print only).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections import Counter

import numpy as np
import torch

from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.method import Budget
from lfd_torch.eval.rollout import run_episode
from lfd_torch.rl import ImpedanceBaseline, SACAgent
from lfd_torch.sim.tasks import PegInHoleEnv


def bench_sac(episodes: int, seed: int, checkpoint_dir: str | None) -> dict:
    agent = SACAgent({"progress": False, "checkpoint_dir": checkpoint_dir}, seed=seed)
    t0 = time.perf_counter()
    records = agent.learn(PegInHoleEnv, None, Budget(episodes=episodes))
    wall = time.perf_counter() - t0
    keys = ("env_s", "policy_s", "logging_s", "update_s", "eval_s", "checkpoint_s")
    tot = {k: float(sum(t[k] for t in agent.timing)) for k in keys}
    n_updates = agent.model._n_updates
    out = {
        "episodes": episodes,
        "seed": seed,
        "wall_s": wall,
        "split_s": tot,
        "other_s": wall - sum(tot.values()),
        "env_steps": int(sum(r.n_steps for r in records)),
        "gradient_steps": int(n_updates),
        "ms_per_env_step": 1e3 * tot["env_s"] / max(1, sum(r.n_steps for r in records)),
        "ms_per_gradient_step": 1e3 * tot["update_s"] / max(1, n_updates),
        "success_rate": float(np.mean([r.success for r in records])),
        "failure_reasons": dict(Counter(r.failure_reason for r in records)),
        "per_episode": [
            {**{k: round(t[k], 4) for k in keys}, "n_steps": r.n_steps, "why": r.failure_reason}
            for t, r in zip(agent.timing, records, strict=True)
        ],
        "returns": [round(r.episode_return, 3) for r in records],
    }
    return out


def bench_clearance(trials: int, angles: list[float], seed: int) -> dict:
    method = ImpedanceBaseline()
    out: dict = {}
    for clearance in (1e-4, 2e-5):
        env = PegInHoleEnv(clearance=clearance)
        rng = np.random.default_rng(seed)
        rows = {}
        for ang in angles:
            succ, depth, steps, why, wall = [], [], [], [], []
            for _ in range(trials):
                r = 1e-4 * np.sqrt(rng.uniform())
                phi = rng.uniform(0, 2 * np.pi)
                err = {
                    "lateral": (r * np.cos(phi), r * np.sin(phi)),
                    "angle_deg": ang,
                    "axis_deg": rng.uniform(0, 360),
                }
                t0 = time.perf_counter()
                spec = EpisodeSpec("clearance", len(wall), int(rng.integers(1 << 30)), {"initial_error": err})
                rec = run_episode(env, method, spec, seed=seed, settle_time=0.0).record
                wall.append(time.perf_counter() - t0)
                succ.append(rec.success)
                depth.append(float(rec.extras["insertion_depth"]))
                steps.append(rec.n_steps)
                why.append(rec.failure_reason)
            rows[str(ang)] = {
                "success_rate": float(np.mean(succ)),
                "depth_mm": [round(1e3 * d, 2) for d in depth],
                "steps": steps,
                "why": why,
                "wall_s_per_episode": float(np.mean(wall)),
            }
            print(f"clearance {clearance * 1e3:.2f} mm, {ang} deg: {rows[str(ang)]}", flush=True)
        out[f"{clearance * 1e3:.2f}mm"] = rows
        env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("sac", "clearance"))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--angles", type=float, nargs="+", default=[0.0, 2.0, 3.0, 4.0, 6.0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoint-dir", default=None)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    if a.what == "sac":
        res = bench_sac(a.episodes, a.seed, a.checkpoint_dir)
    else:
        res = bench_clearance(a.trials, a.angles, a.seed)
    res["load_average"] = list(__import__("os").getloadavg())
    text = json.dumps(res, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
