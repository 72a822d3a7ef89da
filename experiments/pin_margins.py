"""How closely plans and demonstrations pass the PCB task's locating pins, per demonstration set.

    python experiments/pin_margins.py                       # two_phase, demonstration sets 0-4
    python experiments/pin_margins.py --seeds 0 1 --results outputs/two_phase_vs_tpgmm/multirun
    python experiments/pin_margins.py -- method.params.assembly.k=20   # any config override after --

For every demonstration set (``seed``) it records the set as the experiments do (cached under
``--work``), fits the method, plans for each demonstration's own frames (the retrieval episodes), maps
the plan and the demonstration through :meth:`~lfd_torch.sim.tasks.AssemblyEnv.ee_to_fixture` and
reports :meth:`~lfd_torch.sim.tasks.PCBInsertionEnv.pin_margins`: the smallest height of the board
above the pin tops while the notches are not over the pins (``over_pins``, < 0: the plan runs the
board into them) and the board's offset where it drops past the pin tops (``drop``, limit
``clearance / 2``), and the height of the board above its seat at the plan's and the demonstrations'
last point (``end``; seated means < 0.3 mm). ``--rollouts N`` also rolls out the first N retrieval
episodes and reports the same margin of the *executed* board path (up to the stop) and the board's
descent speed where it passes 1 mm above the slide height at the corner (the compliant controller
overshoots more the faster it arrives). With ``--results`` the retrieval success of the same sets is
joined in. Prints a markdown table (mm, mm/s).

    python experiments/pin_margins.py --teacher outputs/two_phase_vs_tpgmm_v1/multirun

prints the teacher's report of every demonstration set found under a sweep directory (the
``dataset.teacher.json`` each job writes where the task version measures clearances, PCB v1 / v2): per set
the smallest clearance of its demonstrations to each feature group while approaching and, for the
features not touched on purpose, while assembling (lip, obstacles, pins until the board is over them),
and the candidates discarded for an approach closer than the limit; for PCB v2 also the robot links'
smallest distance to the fixed obstacles while approaching, with its link / obstacle pair.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_module

from lfd_torch.eval.compare import collect_episodes
from lfd_torch.eval.conditions import fixture_from_goal, make_episode_specs
from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job
from lfd_torch.eval.rollout import run_episode
from lfd_torch.policies.base import EpisodeFrames


def _retrieval_success(episodes: list[dict], method: str, seed: int) -> str:
    """``"k/n"`` of the retrieval episodes of ``method`` on set ``seed`` (``-`` when there are none)."""
    eps = [e for e in episodes if (e["method"], e["seed"], e["condition"]) == (method, seed, "retrieval")]
    return f"{sum(e['success'] for e in eps)}/{len(eps)}" if eps else "-"


def _executed(env, policy, demos, cfg, n: int) -> tuple[list[float], list[float]]:
    """Over-pins margin [m] of the executed board path and corner descent speed [m/s] for the experiment's
    first ``n`` retrieval episodes (same specs, hence the same start seeds, as ``experiments/run.py``)."""
    ev = cfg.eval
    specs = make_episode_specs(
        "retrieval",
        env=env,
        demos=demos,
        run_seed=int(cfg.seed),
        n_retrieval=n,
        n_novel_initial=0,
        n_novel_goal=0,
        goal_offset_xy=float(ev.goal_offset_xy),
        goal_yaw_deg=float(ev.goal_yaw_deg),
        novel_seed=int(ev.novel_seed),
    )
    z_slide = float(env.spec_scene.params["slide_height"])
    margins, speeds = [], []
    for spec in specs:
        path: list[np.ndarray] = []
        record = path.append
        run_episode(
            env,
            policy,
            spec,
            name="pin_margins",
            seed=int(cfg.seed),
            on_step=lambda e, rec=record: rec(e.part_in_fixture()),
            settle_time=float(cfg.env.settle_time),
        )
        p = np.asarray(path)
        margins.append(env.pin_margins(p).over_pins)
        at = np.flatnonzero((p[:-1, 0] < -env.pcb.slide / 2) & (p[:-1, 2] < z_slide + 1e-3))
        speeds.append(float((p[at[0], 2] - p[at[0] + 1, 2]) / env.dt) if at.size else float("nan"))
    return margins, speeds


def margins_for_set(
    method: str, seed: int, work: Path, overrides: list[str], rollouts: int = 0
) -> dict[str, object]:
    """Fit ``method`` on demonstration set ``seed``; pin margins [m] of its retrieval plans and demos
    (and of ``rollouts`` executed retrieval episodes)."""
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        cfg = compose(
            "config", overrides=[f"method={method}", f"seed={seed}", "eval.progress=false", *overrides]
        )
    setup_job(seed, int(cfg.runtime.torch_threads))
    run_dir = work / f"seed_{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    demos, _, _ = load_demonstrations(cfg, run_dir)
    policy = build_method(cfg.method)
    policy.fit(demos)
    env = make_env(cfg, policy.env_requirements())
    env.reset(seed=0)
    plan_m, demo_m, plan_end, demo_end = [], [], [], []
    for d in demos:
        g = d.goal_pose
        env.set_goal(*fixture_from_goal(env, g.position.double().numpy(), g.quaternion.double().numpy()))
        plan = policy.plan(EpisodeFrames(initial=d.initial_pose, goal=g))
        pf = env.ee_to_fixture(plan.positions.numpy(), plan.quaternions.numpy())
        df = env.ee_to_fixture(d.ee_position.numpy(), d.ee_quaternion.numpy())
        plan_m.append(env.pin_margins(pf))
        demo_m.append(env.pin_margins(df))
        plan_end.append(float(pf[-1, 2]))
        demo_end.append(float(df[-1, 2]))
    exec_m, speeds = _executed(env, policy, demos, cfg, rollouts) if rollouts else ([], [])
    env.close()
    info = getattr(policy, "fit_info", {})
    k = {n: info[n] for n in ("k", "k_approach", "k_assembly") if n in info}
    return {
        "k": k,
        "plan_over_pins": float(np.nanmin([m.over_pins for m in plan_m])),
        "demo_over_pins": float(np.nanmin([m.over_pins for m in demo_m])),
        "plan_drop": float(np.nanmax([m.drop_offset for m in plan_m])),
        "demo_drop": float(np.nanmax([m.drop_offset for m in demo_m])),
        "pin_clearance": plan_m[0].pin_clearance,
        "plan_end": (min(plan_end), max(plan_end)),
        "demo_end": (min(demo_end), max(demo_end)),
        "exec_over_pins": exec_m,
        "corner_speed": speeds,
    }


def teacher_table(sweep: Path) -> list[str]:
    """Markdown rows of the teacher's clearance report per demonstration set (module docstring) [mm]."""
    reports: dict[int, dict] = {}
    for path in sorted(Path(sweep).glob("*/seed_*/dataset.teacher.json")):
        seed = int(path.parent.name.removeprefix("seed_"))
        reports.setdefault(seed, json.loads(path.read_text()))  # every method's job records the same set
    if not reports:
        raise FileNotFoundError(f"no */seed_*/dataset.teacher.json under {sweep}")
    groups = ["pins", "walls", "lip", "seat", "obstacles"]
    late = ["pins", "lip", "obstacles"]
    # PCB v2: the robot's links to the fixed obstacles while approaching (and the closest pair)
    links = any("robot_clearance" in r for r in reports.values())
    lines = [
        "| set | demos | discarded | "
        + " | ".join(f"approach: {g}" for g in groups)
        + " | "
        + " | ".join(f"assembling: {g}" for g in late)
        + (" | approach: robot links (closest pair) |" if links else " |"),
        "|---:|---:|---|" + "---:|" * (len(groups) + len(late)) + ("---|" if links else ""),
    ]
    for seed, r in sorted(reports.items()):
        cl = r["clearances"]
        app = [min(c["approach"][g] for c in cl) for g in groups]
        asm = [min(c["assembly"].get(g, float("inf")) for c in cl) for g in late]
        disc = (
            ", ".join(f"{d['seed']} ({d['feature']} {1e3 * d['clearance']:.2f})" for d in r["discarded"])
            or "0"
        )
        row = (
            f"| {seed} | {len(cl)} | {disc} | "
            + " | ".join(f"{1e3 * v:.2f}" for v in app)
            + " | "
            + " | ".join(f"{1e3 * v:.2f}" for v in asm)
            + " |"
        )
        if links:
            k = int(np.argmin([c["approach"]["robot_obstacles"] for c in cl]))
            pair = cl[k].get("robot_pair") or "-"
            row += f" {1e3 * cl[k]['approach']['robot_obstacles']:.2f} ({pair}, demo {k}) |"
        lines.append(row)
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="two_phase")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--work", default="outputs/pin_margins", help="cache of the recorded demonstration sets")
    ap.add_argument("--results", default=None, help="a sweep directory to join the retrieval success from")
    ap.add_argument("--rollouts", type=int, default=0, help="retrieval episodes to roll out per set")
    ap.add_argument("--teacher", default=None, help="a sweep directory: print the teacher's clearance report")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the experiment config")
    args = ap.parse_args(argv)
    if args.teacher:
        print("\n".join(teacher_table(Path(args.teacher))))
        print("\n(mm; 10.00 = 10 mm or farther, the measuring range; approach limit 0.5 mm)")
        return 0
    logging.getLogger().setLevel(logging.ERROR)
    lines = [
        "| set | K | plan over pins | demos over pins | plan drop offset | demos drop offset "
        "| executed over pins | corner speed | plan end height | demos end height "
        f"| retrieval ({args.method}) |",
        "|---:|---|---:|---:|---:|---:|---|---|---|---|---:|",
    ]
    episodes = collect_episodes(args.results)[0] if args.results else []
    for seed in args.seeds:
        r = margins_for_set(args.method, seed, Path(args.work), list(args.overrides), args.rollouts)
        ok = _retrieval_success(episodes, args.method, seed)
        ks = ", ".join(f"{n.removeprefix('k_')} {v}" for n, v in r["k"].items()) or "-"
        lines.append(
            f"| {seed} | {ks} | {1e3 * r['plan_over_pins']:.2f} | {1e3 * r['demo_over_pins']:.2f} | "
            f"{1e3 * r['plan_drop']:.2f} | {1e3 * r['demo_drop']:.2f} | "
            f"{' '.join(f'{1e3 * m:.2f}' for m in r['exec_over_pins']) or '-'} | "
            f"{' '.join(f'{1e3 * v:.0f}' for v in r['corner_speed']) or '-'} | "
            f"{1e3 * r['plan_end'][0]:.2f}-{1e3 * r['plan_end'][1]:.2f} | "
            f"{1e3 * r['demo_end'][0]:.2f}-{1e3 * r['demo_end'][1]:.2f} | {ok} |"
        )
        print(lines[-1], flush=True)
    print(f"\n(mm; drop offset limit {1e3 * r['pin_clearance']:.2f} mm)\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
