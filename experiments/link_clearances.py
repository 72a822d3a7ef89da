"""How closely the robot's links pass the fixed obstacles (camera post, camera, cable duct): in the
demonstrations and in the executed episodes of a method (PCB task v2's link check, issue 10).

    python experiments/link_clearances.py --method two_phase --seed 0 --episodes retrieval:1 retrieval:7 \\
        --work outputs/link_clearances env=pcb_insertion_v2

fits ``method`` on demonstration set ``seed`` (recorded, or read back from ``--work``), then prints per
demonstration the robot links' smallest distance to the fixed obstacles (at the start and over the
approach, from the recorded joint positions, :meth:`PCBInsertionEnv.robot_clearances`) and, for each
``condition:episode`` asked for, the same along the executed episode (the experiment's episode specs,
so the same starts as ``experiments/run.py``), the time of the first contact, and the plan's first
point's distance from the measured start pose.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job
from lfd_torch.eval.rollout import run_episode


def _clearance_at(env, q: np.ndarray) -> dict:
    """:meth:`robot_clearances` with the arm's joints at ``q`` (7,) (a scratch state; nothing stepped)."""
    saved = env.data.qpos.copy()
    env.data.qpos[env.driver.handles.qpos_adr] = q
    try:
        return env.robot_clearances(distmax=0.05)
    finally:
        env.data.qpos[:] = saved


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="two_phase")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", nargs="*", default=[], help="condition:episode to roll out")
    ap.add_argument("--work", default="outputs/link_clearances")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the experiment config")
    args = ap.parse_args(argv)
    logging.getLogger().setLevel(logging.ERROR)
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        cfg = compose(
            "config",
            overrides=[f"method={args.method}", f"seed={args.seed}", "eval.progress=false", *args.overrides],
        )
    setup_job(args.seed, int(cfg.runtime.torch_threads))
    run_dir = Path(args.work) / f"seed_{args.seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    demos, _, _ = load_demonstrations(cfg, run_dir)
    policy = build_method(cfg.method)
    policy.fit(demos)
    env = make_env(cfg, policy.env_requirements())
    env.reset(seed=0)
    print("| demo | at the start [mm] | approach min [mm] | at [s] | closest pair |")
    print("|---:|---:|---:|---:|---|")
    for i, d in enumerate(demos):
        q = d.joint_positions.numpy()
        app = np.flatnonzero(d.phase.numpy() == 0)
        c = [_clearance_at(env, q[k]) for k in app]
        k = int(np.argmin([r["clearance"] for r in c]))
        print(
            f"| {i} | {1e3 * c[0]['clearance']:.2f} | {1e3 * c[k]['clearance']:.2f} "
            f"| {app[k] / demos.fps:.2f} | {c[k]['link']} / {c[k]['obstacle']} |"
        )
    ev = cfg.eval
    wanted: dict[str, list[int]] = {}
    for item in args.episodes:
        cond, ep = item.split(":")
        wanted.setdefault(cond, []).append(int(ep))
    for cond, eps in wanted.items():
        specs = make_episode_specs(
            cond,
            env=env,
            demos=demos,
            run_seed=int(cfg.seed),
            n_retrieval=ev.n_retrieval,
            n_novel_initial=int(ev.n_novel_initial),
            n_novel_goal=int(ev.n_novel_goal),
            goal_offset_xy=float(ev.goal_offset_xy),
            goal_yaw_deg=float(ev.goal_yaw_deg),
            novel_seed=int(ev.novel_seed),
        )
        for spec in specs:
            if spec.episode not in eps:
                continue
            trace: list[tuple[float, dict]] = []
            ep = run_episode(
                env,
                policy,
                spec,
                name="link_clearances",
                seed=int(cfg.seed),
                on_step=lambda e, t=trace: t.append((float(e.data.time), e.robot_clearances(distmax=0.05))),
                settle_time=float(cfg.env.settle_time),
            )
            rec = ep.record
            gen = ep.data.get("generated")
            first = ""
            if gen is not None and len(gen) and len(ep.executed):
                off = float(np.linalg.norm(np.asarray(gen[0]) - np.asarray(ep.executed[0])))
                first = f"; the plan's first point {1e3 * off:.2f} mm from the measured start"
            k = int(np.argmin([r["clearance"] for _, r in trace]))
            early = " ".join(f"{1e3 * r['clearance']:.2f}" for _, r in trace[:5])
            print(
                f"{cond} {spec.episode}: success {rec.success} ({rec.failure_reason}), first collision "
                f"{rec.extras.get('first_collision') or '-'}; links over the first 5 steps {early} mm, "
                f"min {1e3 * trace[k][1]['clearance']:.2f} mm at {trace[k][0]:.2f} s "
                f"({trace[k][1]['link']} / {trace[k][1]['obstacle']}){first}",
                flush=True,
            )
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
