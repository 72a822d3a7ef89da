"""The rollout loop: time in ``Policy.act`` against time in ``env.step`` (seed 000 experiment, PCB task).

Fits each method on one recorded demonstration set (9 demos), rolls out the retrieval episodes with
:func:`lfd_torch.eval.rollout.run_episode` and splits each episode's wall time into planning, the
policy's commands and the rest (the env step: 10 physics steps of the 1 kHz impedance controller per
command, plus the loop). Reported per method and wrench re-query period (``band.query_period_s``:
0 = every command, the default). The policy should not dominate: the ratio act / env step is the
figure of merit (< 1: the simulation dominates).

Run: ``.venv/bin/python benchmarks/bench_policy_loop.py [--episodes 4] [--periods 0 0.02]``.
Prints a markdown section (paste into ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="retrieval episodes per method")
    ap.add_argument("--methods", nargs="+", default=["two_phase", "tpgmm_k13"])
    ap.add_argument("--periods", type=float, nargs="+", default=[0.0, 0.02])
    ap.add_argument("--seed", type=int, default=0, help="demonstration set")
    args = ap.parse_args(argv)
    logging.getLogger().setLevel(logging.ERROR)

    import torch
    from hydra import compose, initialize_config_module

    from lfd_torch.eval.conditions import make_episode_specs
    from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job
    from lfd_torch.eval.rollout import run_episode

    torch.set_num_threads(1)
    os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="bench_hf_home_"))
    work = Path(tempfile.mkdtemp(prefix="bench_policy_loop_"))
    load0 = os.getloadavg()[0]
    rows = []
    for method in args.methods:
        for period in args.periods:
            with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
                cfg = compose(
                    "config",
                    overrides=[
                        f"method={method}",
                        f"seed={args.seed}",
                        f"method.params.band.query_period_s={period}",
                    ],
                )
            setup_job(args.seed, 1)
            demos, _, _ = load_demonstrations(cfg, work)
            policy = build_method(cfg.method)
            policy.fit(demos)
            env = make_env(cfg, policy.env_requirements())
            specs = make_episode_specs(
                "retrieval",
                env=env,
                demos=demos,
                run_seed=args.seed,
                n_retrieval=args.episodes,
                n_novel_initial=0,
                n_novel_goal=0,
                goal_offset_xy=float(cfg.eval.goal_offset_xy),
                goal_yaw_deg=float(cfg.eval.goal_yaw_deg),
                novel_seed=int(cfg.eval.novel_seed),  # the experiment's retrieval episodes
            )
            wall = plan = act = 0.0
            steps = ok = 0
            t0 = time.perf_counter()
            for spec in specs:
                r = run_episode(env, policy, spec, name=method, seed=args.seed).record
                x = r.extras
                wall += x["wall_time_s"]
                plan += x["plan_time_s"]
                act += x["act_time_s"]
                steps += r.n_steps
                ok += r.success
            env.close()
            total = time.perf_counter() - t0
            rest = wall - plan - act
            rows.append(
                f"| {method} | {period:g} | {len(specs)} ({ok} ok) | {steps} | {1e6 * act / steps:.0f} | "
                f"{1e6 * rest / steps:.0f} | {act / rest:.2f} | {1e3 * plan / len(specs):.0f} | "
                f"{100 * act / wall:.0f} % | {total:.1f} |"
            )
            print(rows[-1], flush=True)
    print(
        f"\n{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, load average "
        f"{load0:.1f} at start / {os.getloadavg()[0]:.1f} at end, torch {torch.__version__}, one thread.\n"
    )
    print(
        "| method | wrench re-query period [s] | episodes | commands | act [us / command] | "
        "env step + loop [us / command] | act / env step | plan [ms / episode] | act share of wall "
        "| wall [s] |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
