"""Figures like seed 000's Figs. 8-13 for one demonstration set, every method side by side.

    python experiments/seed000_figures.py --out docs/images/seed000_v1 --set 0 -- env=pcb_insertion_v1
    python experiments/seed000_figures.py --out docs/images/seed000_v0 --set 0 -- env=pcb_insertion

For demonstration set ``--set`` (recorded as the experiments do, cached under ``--work``) it fits
``--methods`` (default two_phase, tpgmm_k8, tpgmm_k13), rolls out the first ``--episodes`` retrieval and
novel-initial episodes of each (the experiments' own episode specs) and writes:

* ``fig08_gaussians_<method>.png``: the Gaussians in their frames (``plot_ellipsoids``);
* ``fig09_retrieval.png`` / ``fig12_novel_initial.png``: demonstrated, generated and executed positions,
  one row per method, the whole task in 3-D and the assembling phase in x-z, both with equal axis
  scaling, and where the board cannot go drawn around the goal (pins, lip, walls:
  :meth:`~lfd_torch.sim.tasks.PCBInsertionEnv.cspace_outlines_xz`, shifted to the end-effector);
* ``fig10_orientation_retrieval.png`` / ``fig13_orientation_novel_initial.png``: the EE orientation
  (quaternion components) of the demonstrations and the executed episodes over time;
* ``fig11_wrench_retrieval.png``: the measured force (x, y, z) of the demonstrations and the executed
  episodes over time.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from hydra import compose, initialize_config_module  # noqa: E402

from lfd_torch.eval.conditions import make_episode_specs  # noqa: E402
from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job  # noqa: E402
from lfd_torch.eval.plots import component_views_of, plot_ellipsoids, save_figure  # noqa: E402
from lfd_torch.eval.rollout import run_episode  # noqa: E402


def _rollouts(cfg, method, env, demos, condition: str, n: int) -> list[dict[str, np.ndarray]]:
    ev = cfg.eval
    counts = {"n_retrieval": 0, "n_novel_initial": 0, "n_novel_goal": 0}
    counts[f"n_{condition}"] = n
    specs = make_episode_specs(
        condition,
        env=env,
        demos=demos,
        run_seed=int(cfg.seed),
        goal_offset_xy=float(ev.goal_offset_xy),
        goal_yaw_deg=float(ev.goal_yaw_deg),
        novel_seed=int(ev.novel_seed),
        **counts,
    )[:n]
    out = []
    for spec in specs:
        rows: list[np.ndarray] = []

        def record(e, rows=rows):
            p, q = e.driver.ee_pose()
            rows.append(np.concatenate([p, q, e.driver.wrench()[:3]]))

        trace = run_episode(
            env, method, spec, seed=int(cfg.seed), on_step=record, settle_time=float(cfg.env.settle_time)
        )
        a = np.asarray(rows)
        quat = a[:, 3:7].copy()
        quat[quat @ quat[0] < 0] *= -1
        out.append(
            {
                "pos": a[:, :3],
                "quat": quat,
                "force": a[:, 7:10],
                "generated": np.asarray(trace.data.get("generated", np.zeros((0, 3)))),
                "success": trace.record.success,
                "failure": trace.record.failure_reason,
            }
        )
    return out


def _positions_figure(demos, runs: dict[str, list[dict]], outlines, goal, path: Path, title: str) -> None:
    methods = list(runs)
    fig = plt.figure(figsize=(12, 4.6 * len(methods)))
    for row, name in enumerate(methods):
        ax = fig.add_subplot(len(methods), 2, 2 * row + 1, projection="3d")
        ax2 = fig.add_subplot(len(methods), 2, 2 * row + 2)
        pts = []
        for d in demos:
            d = d.ee_position.numpy()
            pts.append(d)
            ax.plot(*d.T, color="0.65", lw=0.8)
            ax2.plot(d[:, 0], d[:, 2], color="0.65", lw=0.8)
        for i, r in enumerate(runs[name]):
            c = plt.cm.tab10(i % 10)
            for key, ls, lw in (("generated", "-", 1.3), ("pos", "--", 0.9)):
                p = r[key]
                if len(p):
                    pts.append(p)
                    ax.plot(*p.T, color=c, ls=ls, lw=lw)
                    ax2.plot(p[:, 0], p[:, 2], color=c, ls=ls, lw=lw)
        colours: dict[str, object] = {}
        for label, line in outlines:
            first = label not in colours
            colour = colours.setdefault(label, plt.cm.Dark2(len(colours) % 8))
            ax2.plot(line[:, 0], line[:, 1], color=colour, lw=1.6, label=label if first else None)
        allp = np.concatenate(pts)
        lo, hi = allp.min(0), allp.max(0)
        ctr, span = (lo + hi) / 2, float((hi - lo).max()) / 2
        ax.set_xlim(ctr[0] - span, ctr[0] + span)
        ax.set_ylim(ctr[1] - span, ctr[1] + span)
        ax.set_zlim(ctr[2] - span, ctr[2] + span)
        ax.set_box_aspect((1, 1, 1))
        ok = sum(r["success"] for r in runs[name])
        ax.set_title(
            f"{name}: {ok}/{len(runs[name])} succeeded (solid: generated, dashed: executed)", fontsize=8
        )
        ax2.set_xlim(goal[0] - 0.03, goal[0] + 0.01)
        ax2.set_ylim(goal[2] - 0.004, goal[2] + 0.026)
        ax2.set_aspect("equal", adjustable="box")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("z [m]")
        ax2.set_title(f"{name}: assembling phase, x-z, equal scale", fontsize=8)
        if colours:
            ax2.legend(fontsize=7, loc="upper left")
    save_figure(fig, path, title)


def _profile_figure(demos, runs, key: str, labels: list[str], path: Path, title: str, fps: float) -> None:
    methods = list(runs)
    n = len(labels)
    fig, axes = plt.subplots(len(methods), n, figsize=(3.4 * n, 2.6 * len(methods)), squeeze=False)
    for row, name in enumerate(methods):
        for j in range(n):
            ax = axes[row, j]
            for d in demos:
                v = (d.ee_quaternion if key == "quat" else d.wrench[:, :3]).numpy()
                if key == "quat":
                    v = v * np.sign(v @ v[0])[:, None]
                ax.plot(np.arange(len(v)) / fps, v[:, j], color="0.65", lw=0.7)
            for i, r in enumerate(runs[name]):
                v = r[key]
                ax.plot(np.arange(len(v)) / fps, v[:, j], color=plt.cm.tab10(i % 10), lw=0.9)
            ax.set_title(f"{name}: {labels[j]}", fontsize=8)
            ax.set_xlabel("t [s]", fontsize=7)
    save_figure(fig, path, title)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--set", type=int, default=0, help="demonstration set (run seed)")
    ap.add_argument("--methods", nargs="+", default=["two_phase", "tpgmm_k8", "tpgmm_k13"])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--work", default="outputs/seed000_figures")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the experiment config (e.g. env=...)")
    args = ap.parse_args(argv)
    logging.getLogger().setLevel(logging.ERROR)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[str, dict[str, list[dict]]] = {"retrieval": {}, "novel_initial": {}}
    demos = outlines = goal = None
    for name in args.methods:
        with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
            cfg = compose(
                "config",
                overrides=[f"method={name}", f"seed={args.set}", "eval.progress=false", *args.overrides],
            )
        setup_job(args.set, int(cfg.runtime.torch_threads))
        run_dir = Path(args.work) / str(cfg.env.env_id).replace("/", "_") / f"seed_{args.set}"
        run_dir.mkdir(parents=True, exist_ok=True)
        demos, _, _ = load_demonstrations(cfg, run_dir)
        method = build_method(cfg.method)
        method.fit(demos)
        views = component_views_of(method)
        if views:
            plot_ellipsoids(views, out / f"fig08_gaussians_{name}.png", title=f"{name}, set {args.set}")
        env = make_env(cfg, method.env_requirements())
        env.reset(seed=0)
        if outlines is None and hasattr(env, "cspace_outlines_xz"):
            shift = env.fixture_pos + np.array([0.0, 0.0, float(env.spec_scene.part_offset[2])])
            outlines = [(label, line + shift[[0, 2]]) for label, line in env.cspace_outlines_xz()]
            goal = env.goal_pos.copy()
        for cond in runs:
            runs[cond][name] = _rollouts(cfg, method, env, demos, cond, args.episodes)
        env.close()
    fps = float(demos.fps)
    tag = f"set {args.set}, {args.episodes} episodes per method"
    _positions_figure(
        demos, runs["retrieval"], outlines or [], goal, out / "fig09_retrieval.png", f"retrieval, {tag}"
    )
    _positions_figure(
        demos,
        runs["novel_initial"],
        outlines or [],
        goal,
        out / "fig12_novel_initial.png",
        f"novel initial poses, {tag}",
    )
    ql = ["q_w", "q_x", "q_y", "q_z"]
    _profile_figure(
        demos,
        runs["retrieval"],
        "quat",
        ql,
        out / "fig10_orientation_retrieval.png",
        f"orientation, retrieval, {tag}",
        fps,
    )
    _profile_figure(
        demos,
        runs["novel_initial"],
        "quat",
        ql,
        out / "fig13_orientation_novel_initial.png",
        f"orientation, novel initial, {tag}",
        fps,
    )
    _profile_figure(
        demos,
        runs["retrieval"],
        "force",
        ["f_x [N]", "f_y [N]", "f_z [N]"],
        out / "fig11_wrench_retrieval.png",
        f"force, retrieval, {tag}",
        fps,
    )
    for cond, per in runs.items():
        for name, rs in per.items():
            print(cond, name, [(r["success"], r["failure"]) for r in rs])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
