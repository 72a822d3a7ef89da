"""Task-env rollouts: env physics steps/s vs raw ``mj_step`` for every registered env in its default
action mode (holding and random actions, free space and contact; issue 12's >= 0.3x target), and
parallel rollouts across processes (SB3 ``SubprocVecEnv`` and a process pool, 1 vs 2).

Run: ``.venv/bin/python benchmarks/bench_sim_rollouts.py [--steps 3000 --rounds 5] [--skip-parallel]``.
Numbers go to stdout as a markdown section (paste into ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing as mp
import os
import platform
import time

import gymnasium as gym
import mujoco
import numpy as np

logging.disable(logging.WARNING)  # episodes ended by random actions log a warning each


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


ENV_IDS = {
    "pcb_insertion": "lfd_torch/PCBInsertion-v0",
    "peg_in_hole": "lfd_torch/PegInHole-v0",
    "snap_fit": "lfd_torch/SnapFit-v0",
}


class _Stop(Exception):
    pass


def _demo_contact_state(task: str, k: int = 20) -> tuple[np.ndarray, dict]:
    """MuJoCo state and controller state at the ``k``-th demo step (100 Hz) with contacts (the
    teacher's final press, recorded past the goal)."""
    from lfd_torch.sim.demonstrators import ScriptedDemonstrator, make_demo_env

    demo = ScriptedDemonstrator(task, make_demo_env(task, terminate_on_success=False), replay=False)
    env = demo.env
    step, seen, out = env.step, [0], {}

    def spy(a):
        r = step(a)
        if env.data.ncon > 0:
            seen[0] += 1
            if seen[0] == k:
                out["snap"] = env.snapshot()
                raise _Stop
        return r

    env.step = spy
    try:
        demo.demonstrate(0)
    except _Stop:
        pass
    if "snap" not in out:
        raise RuntimeError(f"{task}: the demonstration made fewer than {k} steps in contact")
    return out["snap"]["_state"], out["snap"]["_control"]


def bench_env(task: str, scene: str) -> tuple:
    """The task's default env at the benchmark state of ``scene`` ("free" / "contact"), its snapshot."""
    import lfd_torch.sim  # noqa: F401

    # no end at the goal: the contact states are the final press on the seat
    kwargs: dict = {"max_episode_time": 1000.0, "terminate_on_success": False}
    if task == "peg_in_hole" and scene == "free":
        kwargs["start_height"] = 0.15  # 15 cm above the bore: 2 s of free-space admittance motion
        kwargs["workspace"] = {"height": 0.2}  # the safety envelope, its height bound above that start
    if task == "peg_in_hole" and scene == "contact":
        # the safety envelope's tilt bound (10 deg) widened: the 7 deg jam tilts the command past it
        kwargs["workspace"] = {"tilt_deg": 30.0}
    env = gym.make(ENV_IDS[task], **kwargs).unwrapped
    if task == "peg_in_hole":
        opts = {"initial_error": {"angle_deg": 7.0 if scene == "contact" else 0.0}}
        env.reset(seed=0, options=opts)
        for _ in range(4 if scene == "contact" else 1):  # contact: jammed at 7 deg under 25 N
            env.step(env.holding_action())
    else:
        env.reset(seed=0)
        if scene == "contact":  # the scripted teacher's state in the assembly phase
            state, control = _demo_contact_state(task)
            mujoco.mj_setState(env.model, env.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
            mujoco.mj_forward(env.model, env.data)
            env.driver.set_control_state(control)
        env.step(env.holding_action())
    if (env.data.ncon > 0) != (scene == "contact"):
        raise RuntimeError(f"{task} {scene}: {env.data.ncon} contacts at the benchmark state")
    return env, env.snapshot()


def env_vs_raw(task: str, scene: str, actions: str, n_steps: int, rounds: int) -> dict[str, float]:
    """Env physics steps/s (controller + monitor + env step) vs raw ``mj_step`` on the same states.

    Per round: from the snapshot, env steps with the holding action or ``action_space.sample()``
    (episodes that end are restored to the snapshot, untimed) until ``n_steps`` physics steps, the
    MuJoCo state kept (untimed) at the start of every env step; then, from each kept state, as many
    raw ``mj_step`` as the env step ran, (a) with that state's ``ctrl`` held (``raw``, the issue's
    measure) and (b) with the torques the env's controller applied at each of those physics steps
    (``raw_env_ctrl``: the same trajectory as the env, so the same contact and solver work; the
    torques are copied after every physics step inside the timed env run, which charges the env
    ~0.3 us per physics step: a conservative ratio). Process CPU time, back to back; the median
    ratio over rounds.
    """
    env, snap = bench_env(task, scene)
    env.action_space.seed(0)
    m, d = env.model, env.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    size = mujoco.mj_stateSize(m, spec)
    mon = env.monitor
    after_step, torques = mon.after_step, []

    def recording(i: int = 0) -> bool:
        torques.append(d.ctrl.copy())
        return after_step(i)

    mon.after_step = recording  # (the env looks the monitor's method up at every env step)
    ratios, ratios_c, rates, raws, raws_c, ncon = [], [], [], [], [], []
    for _ in range(rounds):
        env.restore(snap)
        hold = env.holding_action()
        n, t_env, kept = 0, 0.0, []
        while n < n_steps:
            a = hold if actions == "hold" else env.action_space.sample()
            state = np.empty(size)
            mujoco.mj_getState(m, d, state, spec)
            j0 = len(torques)
            k0 = env._physics_steps
            t0 = time.process_time()
            *_, term, trunc, _ = env.step(a)
            t_env += time.process_time() - t0
            k = env._physics_steps - k0
            n += k
            kept.append((state, k, torques[j0:]))
            ncon.append(d.ncon)
            if term or trunc:
                env.restore(snap)
        del torques[:]
        t_raw = t_raw_c = 0.0
        for state, k, cs in kept:
            mujoco.mj_setState(m, d, state, spec)
            t0 = time.process_time()
            for _ in range(k):
                mujoco.mj_step(m, d)
            t_raw += time.process_time() - t0
            mujoco.mj_setState(m, d, state, spec)
            t0 = time.process_time()
            for c in cs:
                d.ctrl[:] = c
                mujoco.mj_step(m, d)
            t_raw_c += time.process_time() - t0
        rates.append(n / t_env)
        raws.append(n / t_raw)
        raws_c.append(n / t_raw_c)
        ratios.append(t_raw / t_env)
        ratios_c.append(t_raw_c / t_env)
    del mon.after_step
    return {
        "env": float(np.median(rates)),
        "raw": float(np.median(raws)),
        "ratio": float(np.median(ratios)),
        "raw_env_ctrl": float(np.median(raws_c)),
        "ratio_env_ctrl": float(np.median(ratios_c)),
        "contact_share": float(np.mean(np.asarray(ncon) > 0)),
    }


class CpuTimed(gym.Wrapper):
    """Wrapper for a worker's env: counts physics steps and the worker process's CPU time since
    :meth:`cpu_mark` (less load-dependent than the wall clock)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._phys = self._steps = 0
        self._t0 = time.process_time()

    def step(self, action):
        u = self.env.unwrapped
        k0 = u._physics_steps
        out = self.env.step(action)
        self._phys += u._physics_steps - k0
        self._steps += 1
        return out

    def cpu_mark(self) -> None:
        """Start counting."""
        self._phys = self._steps = 0
        self._t0 = time.process_time()

    def cpu_stats(self) -> tuple[float, int, int]:
        """(process CPU seconds, physics steps, env steps) since :meth:`cpu_mark`."""
        return time.process_time() - self._t0, self._phys, self._steps


def _make_env(task: str):
    """An env factory for a worker process (one thread)."""

    def make():
        _one_thread()
        import lfd_torch.sim  # noqa: F401

        return CpuTimed(gym.make(ENV_IDS[task]))

    return make


def vector_scaling(task: str, seconds: float, workers: int) -> dict[str, float]:
    """``workers`` copies of the default env in SB3's ``SubprocVecEnv`` (one process and one thread
    each; random actions, autoreset) for about ``seconds`` of wall clock: env steps/s (wall) and each
    worker's process CPU time per physics step (mean over workers; everything the worker does:
    steps, resets, the pipe). (Gymnasium's ``AsyncVectorEnv`` cannot merge these envs' ``info``
    dicts: ``first_collision`` is a dict in one step and None in another.)"""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = SubprocVecEnv([_make_env(task) for _ in range(workers)], start_method="fork")
    envs.seed(0)
    envs.reset()
    rng = np.random.default_rng(0)
    space = envs.action_space

    def sample() -> np.ndarray:
        return rng.uniform(space.low, space.high, size=(workers, *space.shape))

    for _ in range(2):  # warm-up (kernels, first episode)
        envs.step(sample())
    envs.env_method("cpu_mark")
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        envs.step(sample())
        n += 1
    dt = time.perf_counter() - t0
    stats = envs.env_method("cpu_stats")
    envs.close()
    cpu = sum(s[0] for s in stats)
    phys = sum(s[1] for s in stats)
    return {
        "steps_per_s": workers * n / dt,
        "cpu_us_per_physics_step": 1e6 * cpu / max(1, phys),
        "env_steps": workers * n,
        "physics_per_env_step": phys / max(1, workers * n),
    }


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
    ap.add_argument("--steps", type=int, default=3000, help="physics steps per ratio measurement")
    ap.add_argument("--rounds", type=int, default=5, help="back-to-back rounds (median ratio)")
    ap.add_argument(
        "--vector-seconds", type=float, default=5.0, help="wall seconds per SubprocVecEnv measurement"
    )
    ap.add_argument("--skip-pool", action="store_true", help="no process-pool rollout table")
    ap.add_argument("--skip-parallel", action="store_true", help="only the ratio table")
    ap.add_argument("--skip-ratios", action="store_true", help="only the parallel tables")
    args = ap.parse_args()
    _one_thread()
    print("## Task-env rollouts (`benchmarks/bench_sim_rollouts.py`)\n")
    print(
        f"{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f} at start, mujoco {mujoco.__version__}, one thread per process.\n"
    )
    tasks_ratio = [] if args.skip_ratios else args.tasks
    print(
        "| env (default action mode) | scene | actions | env physics steps/s | raw `mj_step`/s "
        "| ratio (median) | raw, env's torques /s | ratio, env's torques | steps in contact |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for t in tasks_ratio:
        for scene in ("free", "contact"):
            for acts in ("hold", "random"):
                r = env_vs_raw(t, scene, acts, args.steps, args.rounds)
                print(
                    f"| {ENV_IDS[t]} | {scene} | {acts} | {r['env']:.0f} | {r['raw']:.0f} | "
                    f"**{r['ratio']:.2f}** | {r['raw_env_ctrl']:.0f} | {r['ratio_env_ctrl']:.2f} | "
                    f"{100 * r['contact_share']:.0f} % |",
                    flush=True,
                )
    if args.skip_parallel:
        return
    print(
        f"\nSB3 `SubprocVecEnv`, default env, random actions, ~{args.vector_seconds:.0f} s each: env "
        "steps/s (wall clock) and the workers' process CPU time per physics step:\n"
    )
    print(
        "| env | 1 process | 2 processes | scaling | CPU per physics step, 1 process [us] "
        "| 2 processes [us] | physics steps per env step | load avg |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for t in args.tasks:
        one = vector_scaling(t, args.vector_seconds, 1)
        two = vector_scaling(t, args.vector_seconds, 2)
        print(
            f"| {ENV_IDS[t]} | {one['steps_per_s']:.1f} | {two['steps_per_s']:.1f} | "
            f"{two['steps_per_s'] / one['steps_per_s']:.2f}x | {one['cpu_us_per_physics_step']:.1f} | "
            f"{two['cpu_us_per_physics_step']:.1f} | {one['physics_per_env_step']:.1f} | "
            f"{os.getloadavg()[0]:.1f} |",
            flush=True,
        )
    if args.skip_pool:
        print(f"\nLoad average at the end: {os.getloadavg()[0]:.1f}.")
        return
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
