"""The rollout loop: time in ``Policy.act`` against time in ``env.step`` (seed 000 experiment, PCB task).

Fits each method on one recorded demonstration set (9 demos), rolls out the retrieval episodes with
:func:`lfd_torch.eval.rollout.run_episode` and splits each episode's wall time into planning, the
policy's commands and the rest (the env step: 10 physics steps of the 1 kHz impedance controller per
command, plus the loop). Reported per method and wrench re-query period (``band.query_period_s``:
0 = every command, the default; a longer period changes the method and is a variant reported beside
it). The figure of merit is the policy's share of the episode's wall time at the controller's command
rate (target <= 20 %), and act / env step; also as this thread's CPU time in ``act`` and in
``env.step`` (``time.thread_time``), which other processes' load does not inflate the way it
inflates wall time.

Before / after in one run: with ``--baseline REV`` (default ``e21a5ef``, before the cached command
path) the script exports that commit with ``git archive`` and runs the same measurement on both trees
as subprocesses (``PYTHONPATH`` = the tree), alternating ``--rounds`` times, so both see the same
load; it also checks that both trees produce the same episode records. ``--baseline none`` measures
this tree only.

Run: ``.venv/bin/python benchmarks/bench_policy_loop.py [--episodes 4] [--periods 0 0.02] [--rounds 2]``.
Prints a markdown section (paste into ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

ROOT = Path(__file__).resolve().parents[1]
RECORD_KEYS = ("success", "failure_reason", "n_steps", "executed_path_length", "peak_force", "duration_s")


def _cpu_timed(fn, acc: dict[str, float], key: str):
    """``fn`` that adds the calling thread's CPU time in it to ``acc[key]``."""

    def wrapper(*args, **kwargs):
        c0 = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.thread_time() - c0

    return wrapper


def measure(methods: list[str], periods: list[float], episodes: int, seed: int) -> list[dict]:
    """Roll out ``episodes`` retrieval episodes per method and period in this process (this tree)."""
    logging.getLogger().setLevel(logging.ERROR)
    import torch
    from hydra import compose, initialize_config_module

    from lfd_torch.eval.conditions import make_episode_specs
    from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job
    from lfd_torch.eval.rollout import run_episode

    torch.set_num_threads(1)
    os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="bench_hf_home_"))
    work = Path(tempfile.mkdtemp(prefix="bench_policy_loop_"))
    rows = []
    for method in methods:
        for period in periods:
            with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
                cfg = compose(
                    "config",
                    overrides=[
                        f"method={method}",
                        f"seed={seed}",
                        f"method.params.band.query_period_s={period}",
                    ],
                )
            setup_job(seed, 1)
            demos, _, _ = load_demonstrations(cfg, work)
            policy = build_method(cfg.method)
            policy.fit(demos)
            env = make_env(cfg, policy.env_requirements())
            specs = make_episode_specs(
                "retrieval",
                env=env,
                demos=demos,
                run_seed=seed,
                n_retrieval=episodes,
                n_novel_initial=0,
                n_novel_goal=0,
                goal_offset_xy=float(cfg.eval.goal_offset_xy),
                goal_yaw_deg=float(cfg.eval.goal_yaw_deg),
                novel_seed=int(cfg.eval.novel_seed),  # the experiment's retrieval episodes
            )
            # CPU time of this thread in act and in env.step (robust to other processes' load, which
            # inflates wall time by preemption); wall-clock figures come from the episode records
            cpu = {"act": 0.0, "step": 0.0}
            policy.act = _cpu_timed(policy.act, cpu, "act")
            env.step = _cpu_timed(env.step, cpu, "step")
            wall = plan = act = 0.0
            steps = ok = 0
            records = []
            t0 = time.perf_counter()
            for spec in specs:
                r = run_episode(env, policy, spec, name=method, seed=seed).record
                x = r.extras
                wall += x["wall_time_s"]
                plan += x["plan_time_s"]
                act += x["act_time_s"]
                steps += r.n_steps
                ok += r.success
                d = r.as_dict()
                records.append({k: d.get(k) for k in RECORD_KEYS})
            env.close()
            rows.append(
                dict(
                    method=method,
                    period=period,
                    episodes=len(specs),
                    ok=ok,
                    steps=steps,
                    act=act,
                    rest=wall - plan - act,
                    plan=plan,
                    wall=wall,
                    total=time.perf_counter() - t0,
                    cpu_act=cpu["act"],
                    cpu_step=cpu["step"],
                    records=records,
                )
            )
    return rows


def _row(tree: str, r: dict) -> str:
    n = r["steps"]
    return (
        f"| {tree} | {r['method']} | {r['period']:g} | {r['episodes']} ({r['ok']} ok) | {n} | "
        f"{1e6 * r['act'] / n:.0f} | {1e6 * r['rest'] / n:.0f} | {r['act'] / r['rest']:.2f} | "
        f"{1e3 * r['plan'] / r['episodes']:.0f} | {100 * r['act'] / r['wall']:.0f} % | "
        f"{1e6 * r['cpu_act'] / n:.0f} | {1e6 * r['cpu_step'] / n:.0f} | "
        f"{100 * r['cpu_act'] / (r['cpu_act'] + r['cpu_step']):.0f} % | {r['total']:.1f} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="retrieval episodes per method")
    ap.add_argument("--methods", nargs="+", default=["two_phase", "tpgmm_k13"])
    ap.add_argument("--periods", type=float, nargs="+", default=[0.0, 0.02])
    ap.add_argument("--seed", type=int, default=0, help="demonstration set")
    ap.add_argument("--baseline", default="e21a5ef", help="commit to compare with, or 'none'")
    ap.add_argument("--rounds", type=int, default=2, help="alternating before / after runs")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:  # one measurement on the tree in PYTHONPATH, as JSON on the last line
        print(json.dumps(measure(args.methods, args.periods, args.episodes, args.seed)))
        return 0

    load0 = os.getloadavg()[0]
    trees = {"this tree": ROOT}
    if args.baseline != "none":
        base = Path(tempfile.mkdtemp(prefix="bench_policy_loop_base_"))
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", args.baseline], check=True, capture_output=True
        )
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive.stdout, check=True)
        trees = {args.baseline: base, "this tree": ROOT}
    results: dict[str, list[list[dict]]] = {t: [] for t in trees}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--episodes", str(args.episodes)]
    cmd += ["--methods", *args.methods, "--periods", *map(str, args.periods), "--seed", str(args.seed)]
    for _ in range(args.rounds):
        for tree, path in trees.items():
            env = {**os.environ, "PYTHONPATH": str(path)}
            out = subprocess.run(cmd, env=env, cwd=path, capture_output=True, text=True, check=True)
            results[tree].append(json.loads(out.stdout.strip().splitlines()[-1]))
            for r in results[tree][-1]:
                print(_row(tree, r), flush=True)
    import torch

    print(
        f"\n{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, load average "
        f"{load0:.1f} at start / {os.getloadavg()[0]:.1f} at end, torch {torch.__version__}, one thread, "
        f"{args.rounds} alternating rounds per tree.\n"
    )
    print(
        "| tree | method | wrench re-query period [s] | episodes | commands | act [us / command] | "
        "env step + loop [us / command] | act / env step | plan [ms / episode] | act share of wall "
        "| act CPU [us / command] | env.step CPU [us / command] | act share of act + step CPU | wall [s] |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for i in range(args.rounds):
        for tree in trees:
            for r in results[tree][i]:
                print(_row(tree, r))
    if len(trees) == 2:
        (a, ra), (b, rb) = results.items()
        same = all(x["records"] == y["records"] for x, y in zip(ra[0], rb[0], strict=True))
        print(f"\nEpisode records ({', '.join(RECORD_KEYS)}) identical between {a} and {b}: {same}")
        for j, r in enumerate(rb[0]):
            ratio = [run[j]["cpu_act"] / run[j]["steps"] for run in rb]
            old = [run[j]["cpu_act"] / run[j]["steps"] for run in ra]
            print(
                f"- {r['method']}, period {r['period']:g}: act CPU per command {b} / {a} = "
                f"{sum(ratio) / sum(old):.2f} (rounds: "
                + ", ".join(f"{x / y:.2f}" for x, y in zip(ratio, old, strict=True))
                + ")"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
