"""The rollout loop: time in ``Policy.act`` against time in ``env.step`` (seed 000 experiment, PCB task).

Fits each method on one recorded demonstration set (9 demos), rolls out the retrieval episodes with
:func:`lfd_torch.eval.rollout.run_episode` and splits each episode's wall time into planning, the
policy's commands and the rest (the env step: 10 physics steps of the 1 kHz impedance controller per
command, plus the loop). Reported per task version, method and wrench re-query period
(``band.query_period_s``: 0 = every command, the default; a longer period changes the method and is
a variant reported beside it). The figure of merit is the policy's share of the episode's wall time
at the controller's command rate (target <= 20 %), and act / env step; also as this thread's CPU time
in ``act`` and in ``env.step`` (``time.thread_time``), which other processes' load does not inflate
the way it inflates wall time.

The task is pinned (``--env``, a ``conf/env`` name passed as ``env=...``): the before / after
comparison runs ``pcb_insertion`` (v0) on every tree, since the default env of ``conf/config.yaml``
moved from v0 to v1 after e21a5ef; ``--this-tree-envs`` (default ``pcb_insertion_v2``, the task of the
main experiment) are measured on this tree only (older trees may not have them).

Before / after in one run: with ``--baseline REV [REV ...]`` (default ``e21a5ef``, before the cached
command path) the script exports each commit with ``git archive`` and runs the same measurement on
every tree as subprocesses (``PYTHONPATH`` = the tree), alternating ``--rounds`` times, so all see the
same load. It then checks that the trees give the same episodes: the records (success, failure reason,
steps, path length, peak force, duration) bit for bit and within the golden records test's tolerance
(discrete values equal, floats to 1e-9 relative, ``tests/experiments/test_golden_records.py``), and
the stream of actions (every 14-d pose action of every episode: how many are bitwise equal, the
largest difference). ``--baseline none`` measures this tree only.

``--profile N``: after the episodes, each worker replays the recorded observations of the first
method / period through ``act`` (no simulation) under ``cProfile`` and prints the top ``N`` entries
by internal time, and the replay's CPU time per command without the profiler.

Run: ``.venv/bin/python benchmarks/bench_policy_loop.py [--episodes 4] [--periods 0 0.02] [--rounds 2]``.
Prints a markdown section (paste into ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import logging
import math
import os
import platform
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

ROOT = Path(__file__).resolve().parents[1]
RECORD_KEYS = ("success", "failure_reason", "n_steps", "executed_path_length", "peak_force", "duration_s")
#: the task of the before / after comparison (PCB v0: e21a5ef's default, which every tree has)
DEFAULT_ENV = "pcb_insertion"
#: the golden records test's float tolerance (tests/experiments/test_golden_records.py)
REL_TOL, ABS_TOL = 1e-9, 1e-12


def _cpu_timed(fn, acc: dict[str, float], key: str):
    """``fn`` that adds the calling thread's CPU time in it to ``acc[key]``."""

    def wrapper(*args, **kwargs):
        c0 = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.thread_time() - c0

    return wrapper


def _records_close(a: list[dict], b: list[dict]) -> bool:
    """The golden records test's rule: discrete values equal, floats to ``REL_TOL`` relative."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        for k in RECORD_KEYS:
            u, v = x.get(k), y.get(k)
            if isinstance(u, float) and isinstance(v, float):
                if not math.isclose(u, v, rel_tol=REL_TOL, abs_tol=ABS_TOL):
                    return False
            elif u != v:
                return False
    return True


def compose_config(env_name: str, method: str, seed: int, period: float) -> Any:
    """The experiment config of one measurement: ``conf/config.yaml`` with the task pinned
    (``env=<env_name>``), the method, the demonstration set and the wrench re-query period."""
    from hydra import compose, initialize_config_module

    import lfd_torch.eval.pipeline  # noqa: F401  (registers the structured configs)

    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose(
            "config",
            overrides=[
                f"env={env_name}",
                f"method={method}",
                f"seed={seed}",
                f"method.params.band.query_period_s={period}",
            ],
        )


def _largest_record_difference(a: list[dict], b: list[dict]) -> float:
    """The largest relative difference of the records' float fields (``inf`` for unequal discrete
    values or episode counts)."""
    if len(a) != len(b):
        return math.inf
    worst = 0.0
    for x, y in zip(a, b, strict=True):
        for k in RECORD_KEYS:
            u, v = x.get(k), y.get(k)
            if isinstance(u, float) and isinstance(v, float):
                worst = max(worst, abs(u - v) / max(abs(u), abs(v), 1e-300))
            elif u != v:
                return math.inf
    return worst


def measure(
    methods: list[str],
    periods: list[float],
    episodes: int,
    seed: int,
    env_name: str,
    actions_dir: str | None = None,
    profile: int = 0,
) -> list[dict]:
    """Roll out ``episodes`` retrieval episodes per method and period on ``env_name`` in this process
    (this tree); with ``actions_dir`` save each row's actions there (``<env>_<method>_<period>.npy``)."""
    logging.getLogger().setLevel(logging.ERROR)
    import numpy as np
    import torch

    from lfd_torch.eval.conditions import make_episode_specs
    from lfd_torch.eval.method import Observation
    from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job
    from lfd_torch.eval.rollout import run_episode

    torch.set_num_threads(1)
    os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="bench_hf_home_"))
    work = Path(tempfile.mkdtemp(prefix="bench_policy_loop_"))
    rows = []
    for method in methods:
        for period in periods:
            cfg = compose_config(env_name, method, seed, period)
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
            act = policy.act
            timed_act = _cpu_timed(act, cpu, "act")  # the CPU column: act only, not the logging
            actions: list[np.ndarray] = []  # for the action check (a fresh array per call)
            observed: list[list[Observation]] = []  # for --profile only

            def logged_act(observation, timed_act=timed_act, actions=actions, observed=observed):
                if profile:
                    if observation.step == 0:
                        observed.append([])
                    w = observation.info.get("wrench_mean", observation.info.get("wrench"))
                    observed[-1].append(
                        Observation(
                            np.array(observation.obs),
                            {"wrench_mean": np.array(w)},
                            observation.step,
                            observation.time_s,
                        )
                    )
                a = timed_act(observation)
                actions.append(a)
                return a

            policy.act = logged_act
            env.step = _cpu_timed(env.step, cpu, "step")
            wall = plan = act_s = 0.0
            steps = ok = 0
            records = []
            plans = []
            t0 = time.perf_counter()
            for spec in specs:
                r = run_episode(env, policy, spec, name=method, seed=seed).record
                plans.append(policy.last_plan)
                x = r.extras
                wall += x["wall_time_s"]
                plan += x["plan_time_s"]
                act_s += x["act_time_s"]
                steps += r.n_steps
                ok += r.success
                d = r.as_dict()
                records.append({k: d.get(k) for k in RECORD_KEYS})
            total = time.perf_counter() - t0
            env.close()
            if actions_dir is not None:
                np.save(
                    Path(actions_dir) / f"{env_name}_{method}_{period:g}.npy", np.stack(actions).astype(float)
                )
            if profile and not rows:
                _profile_replay(act, policy, plans, observed, profile)
            rows.append(
                dict(
                    env=env_name,
                    method=method,
                    period=period,
                    episodes=len(specs),
                    ok=ok,
                    steps=steps,
                    act=act_s,
                    rest=wall - plan - act_s,
                    plan=plan,
                    wall=wall,
                    total=total,
                    cpu_act=cpu["act"],
                    cpu_step=cpu["step"],
                    records=records,
                )
            )
    return rows


def _profile_replay(act, policy, plans, observed, top: int) -> None:
    """Replay the recorded observations through ``act`` (each episode from its own plan; no
    simulation): CPU time per command, then the same under ``cProfile`` (top ``top`` entries by
    internal time), printed to stderr."""

    def replay() -> int:
        n = 0
        for plan, episode in zip(plans, observed, strict=True):
            if plan is None:
                continue
            policy._plan_error = None  # the replay's plans all exist
            policy.start(plan)
            for observation in episode:
                act(observation)
                n += 1
                if policy.stop_reason:
                    break
        return n

    replay()  # warm
    c0 = time.thread_time()
    n = replay()
    cpu = time.thread_time() - c0
    prof = cProfile.Profile()
    prof.enable()
    replay()
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    print(
        f"replay of {n} recorded observations: act CPU {1e6 * cpu / n:.1f} us / command\n{out.getvalue()}",
        file=sys.stderr,
    )


def _row(tree: str, r: dict) -> str:
    n = r["steps"]
    return (
        f"| {tree} | {r.get('env', '')} | {r['method']} | {r['period']:g} | "
        f"{r['episodes']} ({r['ok']} ok) | {n} | "
        f"{1e6 * r['act'] / n:.0f} | {1e6 * r['rest'] / n:.0f} | {r['act'] / r['rest']:.2f} | "
        f"{1e3 * r['plan'] / r['episodes']:.0f} | {100 * r['act'] / r['wall']:.0f} % | "
        f"{1e6 * r['cpu_act'] / n:.0f} | {1e6 * r['cpu_step'] / n:.0f} | "
        f"{100 * r['cpu_act'] / (r['cpu_act'] + r['cpu_step']):.0f} % | {r['total']:.1f} |"
    )


def _action_check(dir_a: Path, dir_b: Path, name: str) -> str:
    """How the action streams of one row compare between two trees."""
    import numpy as np

    a, b = np.load(dir_a / name), np.load(dir_b / name)
    if a.shape != b.shape:
        return f"{a.shape[0]} / {b.shape[0]} actions (the episodes differ)"
    same = int((a == b).all(axis=1).sum())
    return (
        f"{same} of {a.shape[0]} actions bitwise equal, largest difference {float(np.abs(a - b).max()):.1e}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="retrieval episodes per method")
    ap.add_argument("--methods", nargs="+", default=["two_phase", "tpgmm_k13"])
    ap.add_argument("--periods", type=float, nargs="+", default=[0.0, 0.02])
    ap.add_argument("--seed", type=int, default=0, help="demonstration set")
    ap.add_argument("--env", default=DEFAULT_ENV, help="conf/env of the before / after comparison (v0)")
    ap.add_argument(
        "--this-tree-envs",
        nargs="*",
        default=["pcb_insertion_v2"],
        help="conf/env measured on this tree only",
    )
    ap.add_argument("--baseline", nargs="+", default=["e21a5ef"], help="commits to compare with, or 'none'")
    ap.add_argument("--rounds", type=int, default=2, help="alternating before / after runs")
    ap.add_argument("--profile", type=int, default=0, help="cProfile top N of a replay (stderr)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--actions-dir", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:  # one measurement on the tree in PYTHONPATH, as JSON on the last line
        rows = measure(
            args.methods, args.periods, args.episodes, args.seed, args.env, args.actions_dir, args.profile
        )
        print(json.dumps(rows))
        return 0

    load0 = os.getloadavg()[0]
    trees = {"this tree": ROOT}
    baselines = [] if args.baseline == ["none"] else args.baseline
    if baselines:
        trees = {}
        for rev in baselines:
            base = Path(tempfile.mkdtemp(prefix="bench_policy_loop_base_"))
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True
            )
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive.stdout, check=True)
            trees[rev] = base
        trees["this tree"] = ROOT
    # (tree, env) measurements: the comparison env on every tree, the others on this tree only
    jobs = [(tree, args.env) for tree in trees] + [
        ("this tree", e) for e in args.this_tree_envs if e != args.env
    ]
    results: dict[tuple[str, str], list[list[dict]]] = {job: [] for job in jobs}
    act_dirs = {tree: Path(tempfile.mkdtemp(prefix="bench_policy_loop_actions_")) for tree in trees}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--episodes", str(args.episodes)]
    cmd += ["--methods", *args.methods, "--periods", *map(str, args.periods), "--seed", str(args.seed)]
    for rnd in range(args.rounds):
        for tree, env_name in jobs:
            env = {**os.environ, "PYTHONPATH": str(trees[tree])}
            extra = ["--env", env_name, "--actions-dir", str(act_dirs[tree])]
            if args.profile and rnd == 0:
                extra += ["--profile", str(args.profile)]
            out = subprocess.run(cmd + extra, env=env, cwd=trees[tree], capture_output=True, text=True)
            if out.returncode != 0:
                raise SystemExit(f"worker failed on {tree} ({env_name}):\n{out.stderr[-4000:]}")
            if args.profile and rnd == 0:
                prof = out.stderr[out.stderr.find("replay of") :]
                head = f"### Replay profile, {tree}, {env_name}, {args.methods[0]}"
                print(f"\n{head}\n\n```\n{prof.strip()}\n```\n")
            results[(tree, env_name)].append(json.loads(out.stdout.strip().splitlines()[-1]))
            for r in results[(tree, env_name)][-1]:
                print(_row(tree, r), flush=True)
    import torch

    print(
        f"\n{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
        f"{os.cpu_count()} cores, load average {load0:.1f} at start / {os.getloadavg()[0]:.1f} at end, "
        f"torch {torch.__version__}, one thread, {args.rounds} alternating rounds per tree.\n"
    )
    print(
        "| tree | env | method | wrench re-query period [s] | episodes | commands | act [us / command] | "
        "env step + loop [us / command] | act / env step | plan [ms / episode] | act share of wall "
        "| act CPU [us / command] | env.step CPU [us / command] | act share of act + step CPU | wall [s] |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for i in range(args.rounds):
        for job in jobs:
            for r in results[job][i]:
                print(_row(job[0], r))
    new = results[("this tree", args.env)]
    for rev in baselines:
        old = results[(rev, args.env)]
        pairs = [(x["records"], y["records"]) for x, y in zip(old[0], new[0], strict=True)]
        exact = all(x == y for x, y in pairs)
        close = all(_records_close(x, y) for x, y in pairs)
        worst = max(_largest_record_difference(x, y) for x, y in pairs)
        print(
            f"\nEpisode records ({', '.join(RECORD_KEYS)}) on {args.env}, {rev} against this tree: "
            f"identical bit for bit: {exact}; identical within the golden records tolerance "
            f"(discrete equal, floats to {REL_TOL:g} relative): {close}; largest relative difference of a "
            f"float field: {worst:.1e}"
        )
        for j, r in enumerate(new[0]):
            ratio = [run[j]["cpu_act"] / run[j]["steps"] for run in new]
            base = [run[j]["cpu_act"] / run[j]["steps"] for run in old]
            name = f"{args.env}_{r['method']}_{r['period']:g}.npy"
            print(
                f"- {r['method']}, period {r['period']:g}: act CPU per command this tree / {rev} = "
                f"{sum(ratio) / sum(base):.2f} (rounds: "
                + ", ".join(f"{x / y:.2f}" for x, y in zip(ratio, base, strict=True))
                + f"); actions: {_action_check(act_dirs[rev], act_dirs['this tree'], name)}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
