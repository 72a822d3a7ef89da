"""Task-env rollouts: env steps/s with the controller in the loop vs raw ``mj_step``, and parallel
rollouts across processes (scaling from 1 to 2 worker processes).

Run: ``.venv/bin/python benchmarks/bench_sim_rollouts.py [--episodes 8] [--workers 1 2]``.
Numbers go to stdout as a markdown section (paste into ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import time

import mujoco
import numpy as np


def _one_thread() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def _policy_rollout(args: tuple[str, int]) -> tuple[int, float]:
    """One full episode of a scripted policy; returns (physics steps, CPU seconds)."""
    _one_thread()
    task, seed = args
    t0 = time.process_time()
    if task == "peg_in_hole":
        from lfd_torch.sim.tasks import PegInHoleEnv

        env = PegInHoleEnv(max_episode_time=10.0)
        rng = np.random.default_rng(seed)
        env.reset(
            seed=seed,
            options={
                "initial_error": {
                    "angle_deg": float(rng.uniform(0, 6)),
                    "axis_deg": float(rng.uniform(0, 360)),
                }
            },
        )
        a = np.array([0.0, 0.0, 25.0, 0.0, 0.0])
        while True:
            *_, term, trunc, _info = env.step(a)
            if term or trunc:
                break
        steps = env._physics_steps
    else:
        from lfd_torch.sim.demonstrators import ScriptedDemonstrator

        demo = ScriptedDemonstrator(task)
        demo.demonstrate(seed)
        steps = int(round(demo.env.data.time * 1000))  # replay steps not counted: a lower bound
    return steps, time.process_time() - t0


def steps_per_second(task: str, n_steps: int = 5000, contact: bool = False) -> dict[str, float]:
    """Env physics steps/s (controller + monitoring in the loop) vs raw mj_step on the same scene.

    ``contact=False``: the Panda holds the part in free space (demo env, Cartesian impedance);
    ``contact=True`` (peg only): the peg jammed at 7 deg under the 25 N fixed-force admittance.
    """
    from lfd_torch.sim.demonstrators import make_demo_env
    from lfd_torch.sim.tasks import PegInHoleEnv

    if contact:
        env = PegInHoleEnv(max_episode_time=1000.0)
        env.reset(seed=0, options={"initial_error": {"angle_deg": 7.0}})
        a = np.array([0.0, 0.0, 25.0, 0.0, 0.0])
        for _ in range(4):  # reach the jam
            env.step(a)
    else:
        env = make_demo_env(task, 100.0)
        env.reset(seed=0)
        p, q = env.driver.ee_pose()
        a = np.concatenate([p, q, np.zeros(6), [0.0]])
        env.step(a)
    t0 = time.process_time()
    n = 0
    while n < n_steps:
        *_, term, trunc, _ = env.step(a)
        n += env.n_substeps
        if term or trunc:
            env.reset(seed=n)
    t_env = time.process_time() - t0
    m, d = env.model, env.data
    t0 = time.process_time()
    for _ in range(n_steps):
        mujoco.mj_step(m, d)
    t_raw = time.process_time() - t0
    return {"env": n / t_env, "raw": n_steps / t_raw, "ncon": float(d.ncon)}


def parallel(task: str, episodes: int, workers: int) -> tuple[float, int]:
    """Wall time [s] of ``episodes`` rollouts over ``workers`` processes; total physics steps."""
    jobs = [(task, 1000 + i) for i in range(episodes)]
    t0 = time.perf_counter()
    if workers == 1:
        res = [_policy_rollout(j) for j in jobs]
    else:
        ctx = mp.get_context("fork")
        with ctx.Pool(workers) as pool:
            res = pool.map(_policy_rollout, jobs, chunksize=1)
    return time.perf_counter() - t0, sum(r[0] for r in res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", nargs="+", default=["pcb_insertion", "peg_in_hole", "snap_fit"])
    args = ap.parse_args()
    _one_thread()
    print("## Task-env rollouts (`benchmarks/bench_sim_rollouts.py`)\n")
    print(
        f"{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f} at start, mujoco {mujoco.__version__}, one thread per process.\n"
    )
    print("| task / scene | env physics steps/s (controller + monitor) | raw `mj_step`/s | ratio |")
    print("|---|---|---|---|")
    cases = [(t, False) for t in args.tasks] + (
        [("peg_in_hole", True)] if "peg_in_hole" in args.tasks else []
    )
    for t, c in cases:
        s = steps_per_second(t, contact=c)
        label = f"{t}, {'jammed in the hole (admittance)' if c else 'free space (impedance)'}"
        print(f"| {label} | {s['env']:.0f} | {s['raw']:.0f} | {s['env'] / s['raw']:.2f} |", flush=True)
    print(
        f"\nParallel rollouts, {args.episodes} episodes per task (peg: fixed-force baseline, 0-6 deg; "
        f"pcb / snap: scripted demonstrator incl. replay), best of {args.repeats} wall times:\n"
    )
    print("| task | " + " | ".join(f"{w} proc" for w in args.workers) + " | speed-up | load avg |")
    print("|---|" + "---|" * len(args.workers) + "---|---|")
    for t in args.tasks:
        # best of `repeats` wall times: the machine is shared, the minimum is the least disturbed run
        times = [min(parallel(t, args.episodes, w)[0] for _ in range(args.repeats)) for w in args.workers]
        cells = " | ".join(f"{x:.1f} s" for x in times)
        print(f"| {t} | {cells} | {times[0] / times[-1]:.2f}x | {os.getloadavg()[0]:.1f} |", flush=True)
    print(f"\nLoad average at the end: {os.getloadavg()[0]:.1f}.")


if __name__ == "__main__":
    main()
