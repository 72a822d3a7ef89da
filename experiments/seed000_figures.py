"""Figures like seed 000's Figs. 8-13 for one demonstration set, every method side by side.

    python experiments/seed000_figures.py --out docs/images/seed000_v2 -- experiment=two_phase_vs_tpgmm_v2
    python experiments/seed000_figures.py --out docs/images/seed000_v1 --set 1 -- env=pcb_insertion_v1

For demonstration set ``--set`` (recorded as the experiments record it: the run seed's teacher seeds,
deterministic, cached under ``--work``) it fits ``--methods`` (default: the paper's three, two_phase,
tpgmm_k8, tpgmm_k13), rolls out the experiment's own first ``--retrieval`` retrieval and ``--novel``
novel-initial episodes of each (defaults 9 and 4: the paper's Tables 1 and 2) and writes:

* ``fig08_gaussians_<method>.png``: the Gaussians in their frames (``plot_ellipsoids``), each panel
  with equal axis scaling; the panels in the goal and pre-assembly frames draw where the end-effector
  cannot go around the goal (pins, lip, x walls: ``PCBInsertionEnv.cspace_outlines_xz``, shifted from
  the board's bottom centre to the end-effector; in the pre-assembly frame through the averaged
  pre-assembly pose, so up to the demonstrations' scatter of their own switch poses);
* ``fig09_retrieval.png`` / ``fig12_novel_initial.png``: demonstrated (grey), generated (solid, ``*``
  start, ``o`` end) and executed (dashed) positions, one row per method: the whole task in 3-D with the
  initial and goal frames (red / green / blue axes), and the assembling phase in x-z, both with equal
  axis scaling and the same outlines drawn around the goal;
* ``fig10_orientation_retrieval.png``: the approaching phase's orientation in the pre-assembly frame
  (``q_pre^-1 q``, ``w >= 0``) against the position's z in that frame, as the paper's Fig. 10:
  demonstrated (grey), retrieved (the plan's orientations, blue) and recorded (orange);
* ``fig13_orientation_novel_initial.png``: the same along time for the novel initial poses, as Fig. 13:
  the orientation policy's output as commanded at every step (blue) and the recorded one (orange);
* ``fig11_wrench_retrieval.png``: the assembling phase's wrench, as Fig. 11: demonstrated (grey) and the
  wrench policy's retrieved profile along the plan of the first retrieval episode (blue; shaded: +-3
  standard deviations of each component, the diagonal of the GMR covariance) against the path still to
  go to the goal (the last 4 mm; the wrench policy is queried by position).

The approaching phase of every trajectory (demonstration, plan, recorded episode, any method) ends where
it passes closest to the pre-assembly position, so every method is cut by the same rule (the baselines
have no phases of their own); the pre-assembly frame is two_phase's (eq. 9, from the demonstrations).
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from hydra import compose, initialize_config_module  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from lfd_torch.eval.conditions import make_episode_specs  # noqa: E402
from lfd_torch.eval.pipeline import build_method, load_demonstrations, make_env, setup_job  # noqa: E402
from lfd_torch.eval.plots import (  # noqa: E402
    component_views_of,
    draw_trajectories,
    orientation_in_frame,
    outlines_in_frame,
    plot_ellipsoids,
    save_figure,
)
from lfd_torch.eval.rollout import run_episode  # noqa: E402

QUAT_LABELS = ("q_w", "q_x", "q_y", "q_z")
WRENCH_LABELS = ("f_x [N]", "f_y [N]", "f_z [N]", "t_x [Nm]", "t_y [Nm]", "t_z [Nm]")


def _np(x: Any) -> np.ndarray:
    return x.detach().cpu().double().numpy() if hasattr(x, "detach") else np.asarray(x, dtype=np.float64)


def approach_end(positions: np.ndarray, pre_position: np.ndarray) -> int:
    """Index where a trajectory (T, 3) passes closest to the pre-assembly position (3,): the last index
    of its approaching phase under the rule every method is cut by (module docstring)."""
    if len(positions) == 0:
        raise ValueError("approach_end: empty trajectory")
    return int(np.argmin(np.linalg.norm(positions - pre_position, axis=1)))


def _rollouts(cfg, method, env, demos, condition: str, n: int) -> list[dict[str, Any]]:
    """The experiment's first ``n`` episodes of ``condition``, measured per step."""
    if n <= 0:
        return []
    ev = cfg.eval
    counts = {"n_retrieval": 0, "n_novel_initial": 0, "n_novel_goal": 0, f"n_{condition}": n}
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
            q_cmd = e.driver.control_state()["quat_d"]
            rows.append(np.concatenate([p, q, np.full(4, np.nan) if q_cmd is None else q_cmd]))

        trace = run_episode(
            env, method, spec, seed=int(cfg.seed), on_step=record, settle_time=float(cfg.env.settle_time)
        )
        a = np.asarray(rows)
        plan = getattr(method, "last_plan", None)
        ex = {} if plan is None else plan.extras
        out.append(
            {
                "pos": a[:, :3],
                "quat": a[:, 3:7],
                "quat_cmd": a[:, 7:11],
                "dt": 1.0 / float(cfg.env.policy_rate),
                "plan_pos": np.zeros((0, 3)) if plan is None else _np(plan.positions),
                "plan_quat": np.zeros((0, 4)) if plan is None else _np(plan.quaternions),
                "plan_wrench": _np(ex["wrench"]) if "wrench" in ex else None,
                "plan_wrench_cov": _np(ex["wrench_cov"]) if "wrench_cov" in ex else None,
                "initial": None if "initial_pose" not in ex else ex["initial_pose"],
                "success": trace.record.success,
                "failure": trace.record.failure_reason,
            }
        )
    return out


def _row_title(name: str, runs: list[dict]) -> str:
    ok = sum(r["success"] for r in runs)
    fails: dict[str, int] = {}
    for r in runs:
        if not r["success"]:
            fails[r["failure"]] = fails.get(r["failure"], 0) + 1
    tail = "" if not fails else " (" + ", ".join(f"{k} {v}" for k, v in sorted(fails.items())) + ")"
    return f"{name}: {ok}/{len(runs)} succeeded{tail}"


def _positions_figure(demos, runs, outlines, goal, path: Path, title: str, dpi: int) -> None:
    methods = list(runs)
    fig = plt.figure(figsize=(10, 4.0 * len(methods)))
    allx = np.concatenate([line for _, line in outlines]) if outlines else None
    window = None
    if allx is not None:
        (x0, z0), (x1, z1) = allx.min(0), allx.max(0)
        window = (x0 - 0.003, x1 + 0.003, z0 - 0.0015, z1 + 0.008)
    gp, gq = _np(goal.position), _np(goal.quaternion)
    for row, name in enumerate(methods):
        ax = fig.add_subplot(len(methods), 2, 2 * row + 1, projection="3d")
        ax2 = fig.add_subplot(len(methods), 2, 2 * row + 2)
        rs = runs[name]
        frames = [
            (_np(r["initial"].position), _np(r["initial"].quaternion)) for r in rs if r["initial"] is not None
        ]
        draw_trajectories(
            ax,
            ax2,
            [d.ee_position for d in demos],
            [r["plan_pos"] for r in rs],
            executed=[r["pos"] for r in rs],
            outlines=outlines,
            outline_y=float(gp[1]),
            frames=[*frames, (gp, gq)],
            window=window,
        )
        ax.set_title(
            f"{_row_title(name, rs)}\ngrey: demonstrated, solid: generated, dashed: executed", fontsize=8
        )
        ax2.set_title(
            f"{name}: assembling phase, x-z, equal scale; black: where the end-effector cannot go", fontsize=8
        )
    save_figure(fig, path, title, dpi=dpi)


def _orientation_figure(demos, runs, pre, path: Path, title: str, dpi: int, *, along: str) -> None:
    """``along="z"``: against z in the pre-assembly frame (Fig. 10, demos + plan + recorded);
    ``along="time"``: against time (Fig. 13, commanded + recorded)."""
    methods = list(runs)
    pp, pq = _np(pre.position), _np(pre.quaternion)
    from lfd_torch.geometry.quat_np import quat_to_matrix

    r_pre = quat_to_matrix(pq)
    fig, axes = plt.subplots(len(methods), 4, figsize=(13, 2.5 * len(methods)), squeeze=False)

    def z_pre(p: np.ndarray) -> np.ndarray:
        return ((p - pp) @ r_pre)[:, 2]

    for row, name in enumerate(methods):
        curves: list[tuple[np.ndarray, np.ndarray, dict]] = []
        if along == "z":
            for d in demos:
                p, q = _np(d.ee_position), _np(d.ee_quaternion)
                k = approach_end(p, pp) + 1
                curves.append((z_pre(p[:k]), orientation_in_frame(q[:k], pq), dict(color="0.65", lw=0.7)))
        for r in runs[name]:
            if along == "z" and len(r["plan_pos"]):
                k = approach_end(r["plan_pos"], pp) + 1
                x = z_pre(r["plan_pos"][:k])
                curves.append(
                    (x, orientation_in_frame(r["plan_quat"][:k], pq), dict(color="tab:blue", lw=1.0))
                )
            k = approach_end(r["pos"], pp) + 1
            x = z_pre(r["pos"][:k]) if along == "z" else np.arange(k) * r["dt"]
            if along == "time":
                ok = np.isfinite(r["quat_cmd"][:k, 0])
                curves.append(
                    (x[ok], orientation_in_frame(r["quat_cmd"][:k][ok], pq), dict(color="tab:blue", lw=1.0))
                )
            curves.append(
                (x, orientation_in_frame(r["quat"][:k], pq), dict(color="tab:orange", lw=0.9, ls="--"))
            )
        for j in range(4):
            ax = axes[row, j]
            for x, q, style in curves:
                ax.plot(x, q[:, j], **style)
            ax.set_title(f"{name}: {QUAT_LABELS[j]}", fontsize=8)
            ax.set_xlabel("z in the pre-assembly frame [m]" if along == "z" else "t [s]", fontsize=7)
            ax.tick_params(labelsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(5))
    save_figure(fig, path, title, dpi=dpi)


def remaining_path(positions: np.ndarray) -> np.ndarray:
    """Path length still to go to a trajectory's end (T, 3) -> (T,) [m] (0 at the last point)."""
    seg = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    return np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])


def _wrench_figure(demos, runs, pre, path: Path, title: str, dpi: int) -> None:
    """Fig. 11: the assembling phase's wrench against the path still to go to the goal [mm], its last 4 mm
    (on v2's set 0 the demonstrated and retrieved wrenches are zero before the last ~1.5 mm, the drop
    onto the seat and the press)."""
    methods = list(runs)
    pp = _np(pre.position)
    fig, axes = plt.subplots(len(methods), 6, figsize=(16, 2.4 * len(methods)), squeeze=False)
    for row, name in enumerate(methods):
        r = runs[name][0] if runs[name] else None
        for j in range(6):
            ax = axes[row, j]
            for d in demos:
                p, w = _np(d.ee_position), _np(d.wrench)
                k = approach_end(p, pp)
                ax.plot(1e3 * remaining_path(p[k:]), w[k:, j], color="0.65", lw=0.7)
            if r is not None and r["plan_wrench"] is not None and len(r["plan_pos"]):
                k = approach_end(r["plan_pos"], pp)
                w = r["plan_wrench"][k:, j]
                s = 1e3 * remaining_path(r["plan_pos"][k:])
                cov = r["plan_wrench_cov"]
                if cov is not None:
                    sd = np.sqrt(np.clip(cov[k:, j, j] if cov.ndim == 3 else cov[k:, j], 0.0, None))
                    ax.fill_between(s, w - 3 * sd, w + 3 * sd, color="tab:blue", alpha=0.15, lw=0)
                ax.plot(s, w, color="tab:blue", lw=1.1)
            ax.set_xlim(4.0, -0.2)
            ax.set_title(f"{name}: {WRENCH_LABELS[j]}", fontsize=8)
            ax.set_xlabel("path to the goal [mm]", fontsize=7)
            ax.tick_params(labelsize=7)
    save_figure(fig, path, title, dpi=dpi)


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def split_lengths(positions: np.ndarray, pre_position: np.ndarray) -> tuple[float, float]:
    """Path length [m] of a trajectory (T, 3) before and after its closest pass to the pre-assembly
    position (the approaching and assembling parts, :func:`approach_end`)."""
    k = approach_end(positions, pre_position)
    return _length(positions[: k + 1]), _length(positions[k:])


def length_table(demos, runs: dict[str, dict[str, list[dict]]], pre) -> str:
    """Markdown: generated and executed path lengths split into the approaching and assembling parts,
    mean ± sd over the rolled-out episodes, per condition and method, and the demonstrations'."""

    def ms(v: list[float]) -> str:
        return f"{1e3 * np.mean(v):.0f} ± {1e3 * np.std(v, ddof=1) if len(v) > 1 else 0.0:.0f}"

    pp = _np(pre.position)
    lines = [
        "| condition | method | episodes | generated: approaching [mm] | assembling [mm] "
        "| executed: approaching [mm] | assembling [mm] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    d = [split_lengths(_np(x.ee_position), pp) for x in demos]
    lines.append(f"| - | demonstrations | {len(d)} | {ms([a for a, _ in d])} | {ms([b for _, b in d])} | | |")
    for cond, per in runs.items():
        for name, rs in per.items():
            g = [split_lengths(r["plan_pos"], pp) for r in rs if len(r["plan_pos"])]
            e = [split_lengths(r["pos"], pp) for r in rs]
            lines.append(
                f"| {cond} | {name} | {len(rs)} | {ms([a for a, _ in g])} | {ms([b for _, b in g])} "
                f"| {ms([a for a, _ in e])} | {ms([b for _, b in e])} |"
            )
    return "\n".join(lines)


def _compose(name: str, set_id: int, overrides: list[str]):
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        return compose(
            "config", overrides=[f"method={name}", f"seed={set_id}", "eval.progress=false", *overrides]
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--set", type=int, default=0, help="demonstration set (run seed)")
    ap.add_argument("--methods", nargs="+", default=["two_phase", "tpgmm_k8", "tpgmm_k13"])
    ap.add_argument("--retrieval", type=int, default=9, help="retrieval episodes per method (Table 1: 9)")
    ap.add_argument("--novel", type=int, default=4, help="novel-initial episodes per method (Table 2: 4)")
    ap.add_argument("--work", default="outputs/seed000_figures")
    ap.add_argument("--dpi", type=int, default=72)
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the experiment config (e.g. env=...)")
    args = ap.parse_args(argv)
    logging.getLogger().setLevel(logging.ERROR)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    counts = {"retrieval": args.retrieval, "novel_initial": args.novel}
    runs: dict[str, dict[str, list[dict]]] = {c: {} for c in counts}
    demos = None
    outlines: list[tuple[str, np.ndarray]] = []
    goal = pre = None
    fitted: list[tuple[str, Any]] = []
    for name in args.methods:
        cfg = _compose(name, args.set, list(args.overrides))
        setup_job(args.set, int(cfg.runtime.torch_threads))
        run_dir = Path(args.work) / str(cfg.env.env_id).replace("/", "_") / f"seed_{args.set}"
        run_dir.mkdir(parents=True, exist_ok=True)
        demos, _, _ = load_demonstrations(cfg, run_dir)
        method = build_method(cfg.method)
        method.fit(demos)
        env = make_env(cfg, method.env_requirements())
        env.reset(seed=0)
        if goal is None:
            from lfd_torch.data import Pose

            goal = Pose(np.asarray(env.goal_pos, float), np.asarray(env.goal_quat, float))
            if hasattr(env, "cspace_outlines_xz"):
                shift = env.fixture_pos + np.array([0.0, 0.0, float(env.spec_scene.part_offset[2])])
                outlines = [(label, line + shift[[0, 2]]) for label, line in env.cspace_outlines_xz()]
        if pre is None and hasattr(method, "pre_assembly"):
            pre = method.pre_assembly.compose(goal)
        for cond, n in counts.items():
            runs[cond][name] = _rollouts(cfg, method, env, demos, cond, n)
        env.close()
        fitted.append((name, method))
    assert demos is not None and goal is not None
    if pre is None:  # no two-phase method among --methods: the frame from a default two_phase fit
        from lfd_torch.policies import make_policy

        pre = make_policy("two_phase").fit(demos).pre_assembly.compose(goal)
    world3 = [
        (label, np.c_[line[:, 0], np.full(len(line), float(goal.position[1])), line[:, 1]])
        for label, line in outlines
    ]
    frames = {"goal": goal, "pre_assembly": pre}
    for name, method in fitted:
        views = component_views_of(method)
        if not views:
            continue
        per_view = []
        for v in views:
            key = next((k for k in frames if f"/ {k} frame" in v.title), None)
            f = frames.get(key) if key else None
            per_view.append(
                [] if f is None else outlines_in_frame(world3, _np(f.position), _np(f.quaternion))
            )
        plot_ellipsoids(
            views,
            out / f"fig08_gaussians_{name}.png",
            title=f"{name}, set {args.set} (black: the fixture, in the goal / pre-assembly frames)",
            outlines=per_view,
            dpi=args.dpi,
        )
    tag = f"set {args.set}"
    ret, nov = runs["retrieval"], runs["novel_initial"]
    _positions_figure(demos, ret, outlines, goal, out / "fig09_retrieval.png", f"retrieval, {tag}", args.dpi)
    _positions_figure(
        demos, nov, outlines, goal, out / "fig12_novel_initial.png", f"novel initial poses, {tag}", args.dpi
    )
    _orientation_figure(
        demos,
        ret,
        pre,
        out / "fig10_orientation_retrieval.png",
        f"approaching phase, orientation in the pre-assembly frame, retrieval, {tag} "
        "(grey: demonstrated, blue: retrieved, orange dashed: recorded)",
        args.dpi,
        along="z",
    )
    _orientation_figure(
        demos,
        nov,
        pre,
        out / "fig13_orientation_novel_initial.png",
        f"approaching phase, orientation in the pre-assembly frame, novel initial poses, {tag} "
        "(blue: commanded by the orientation policy, orange dashed: recorded)",
        args.dpi,
        along="time",
    )
    _wrench_figure(
        demos,
        ret,
        pre,
        out / "fig11_wrench_retrieval.png",
        f"assembling phase, wrench, {tag} (grey: demonstrated; blue: retrieved along retrieval "
        "episode 0's plan, shaded +-3 sd)",
        args.dpi,
    )
    for cond, per in runs.items():
        for name, rs in per.items():
            print(cond, name, [(r["success"], r["failure"]) for r in rs])
    print(length_table(demos, runs, pre))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
