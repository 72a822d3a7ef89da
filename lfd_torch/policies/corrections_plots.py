"""Plots of the corrections policy (seed 001 Fig. 4, 6 and 8) and of the corrections experiment.

* :func:`plot_joint_space` -- per moving joint against the decaying variable x: the aligned
  demonstrations (grey), the original Gaussians' 2-sigma ellipses (red), the added correction
  Gaussians (blue, with their ``x~``), the GMR reference before (dashed) and after the corrections;
* :func:`plot_corrections_cartesian` -- the part site (fixture frame) of the training roll-outs,
  the collisions (x), the operator's ideal (o) and reached (^) poses, and the evaluation roll-outs;
* :func:`plot_corrections_until_success` -- over demonstration sets: the distribution of the corrections
  needed and the success rate after k corrections (from the training records of many runs);
* :func:`plot_tp_target_frame` -- Fig. 4 / 6 for the TP-GMM variant
  (:class:`~lfd_torch.policies.corrections_tp.CorrectionTPGMMPolicy`): the target-frame GMM's position
  and orientation components against x, the added Gaussians marked, TP-GMR before / after, over the
  whole of x and zoomed in on the corrections;
* :func:`plot_tp_cartesian` -- Fig. 8 for it: the training roll-outs, collisions and corrections in the
  target frame, and in the world at a moved receptacle (the corrections carried over with it).
* :func:`plot_sensitivity` -- the sensitivity study: corrections until success against each
  parameter's value, one panel per parameter.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from lfd_torch.eval.plots import save_figure  # noqa: E402

__all__ = [
    "plot_joint_space",
    "plot_corrections_cartesian",
    "plot_corrections_until_success",
    "plot_tp_target_frame",
    "plot_tp_cartesian",
    "plot_sensitivity",
]

_JOINT_NAMES = ("q1", "q2", "q3", "q4", "q5", "q6", "q7")


def _ellipse(ax: Any, mean: np.ndarray, cov: np.ndarray, color: str, lw: float = 1.0) -> None:
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    vals = np.clip(vals, 0.0, None)
    ang = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
    ax.add_patch(
        Ellipse(mean, 4 * np.sqrt(vals[1]), 4 * np.sqrt(vals[0]), angle=ang, fill=False, color=color, lw=lw)
    )


def plot_joint_space(policy: Any, path: Path) -> Path:
    """Fig. 4 / 6: the GMM and the GMR in joint space, before and after the corrections."""
    g0, g = policy.gmm_initial, policy.gmm
    k0 = g0.n_components
    fig, axes = plt.subplots(2, 4, figsize=(16, 7))
    xs = np.linspace(0, 1, 200)
    axes.ravel()[-1].axis("off")
    for j, ax in enumerate(axes.ravel()[:7]):
        for d in policy.data_x:
            ax.plot(d[:, 0], d[:, j + 1], color="0.75", lw=0.7)
        means, covs = g.means.detach().numpy(), g.covariances.detach().numpy()
        for k in range(means.shape[0]):
            sub = covs[k][np.ix_([0, j + 1], [0, j + 1])]
            _ellipse(
                ax, means[k, [0, j + 1]], sub, "tab:red" if k < k0 else "tab:blue", 1.0 if k < k0 else 1.6
            )
        ref0 = policy._history[0]
        ax.plot(xs, ref0[:, j], "k--", lw=1.0, label="GMR before")
        if len(policy._history) > 1:
            ref1 = policy._history[-1]
            ax.plot(xs, ref1[:, j], color="tab:purple", lw=1.4, label="GMR after")
        for ev in policy.corrections:
            ax.plot(ev.x_tilde, ev.y_tilde[j], "b*", ms=8)
        ax.set_xlabel("decaying variable x")
        ax.set_ylabel(f"{_JOINT_NAMES[j]} [rad]")
    axes[0, 0].legend(fontsize=7)
    n = len(policy.corrections)
    title = (
        f"{policy.name}: GMM (red: K = {k0} by BIC, blue: {g.n_components - k0} added) and GMR "
        f"before (dashed) / after {n} correction(s)"
    )
    return save_figure(fig, path, title)


def plot_corrections_cartesian(policy: Any, traces: Mapping[str, Sequence[Any]], path: Path) -> Path:
    """Fig. 8: training roll-outs, collisions and corrections, evaluation roll-outs (fixture frame)."""
    fig = plt.figure(figsize=(12, 5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    cmap = plt.get_cmap("viridis")
    n = max(1, len(policy._train_tips))
    for i, tips in enumerate(policy._train_tips):
        c = cmap(i / max(1, n - 1))
        ax3.plot(*(tips * 1000).T, color=c, lw=1.0, label=f"train {i}")
        ax2.plot(tips[:, 1] * 1000, tips[:, 2] * 1000, color=c, lw=1.0)
    for ev in policy.corrections:
        for key, mk in (("tip_collision", "x"), ("tip_ideal", "o"), ("tip_reached", "^")):
            p = np.asarray(getattr(ev, key)) * 1000
            ax3.scatter(*p, marker=mk, color="tab:red" if ev.wrong else "k", s=30)
            ax2.scatter(p[1], p[2], marker=mk, color="tab:red" if ev.wrong else "k", s=30)
    for trs in traces.values():
        for t in trs[:5]:
            tips = t.data.get("tips")
            if tips is not None and len(tips):
                ax3.plot(*(np.asarray(tips) * 1000).T, color="tab:orange", lw=0.8, alpha=0.7)
                ax2.plot(
                    np.asarray(tips)[:, 1] * 1000, np.asarray(tips)[:, 2] * 1000, color="tab:orange", lw=0.8
                )
    ax3.set_xlabel("x [mm]")
    ax3.set_ylabel("y [mm]")
    ax3.set_zlabel("z [mm]")
    ax2.set_xlabel("y [mm] (fixture)")
    ax2.set_ylabel("z [mm]")
    ax2.set_ylim(-5, 60)
    ax2.set_xlim(-30, 30)
    ax3.legend(fontsize=6)
    return save_figure(
        fig,
        path,
        f"{policy.name}: part tip in the fixture frame; x collision, o operator's ideal, ^ reached "
        "(red: wrong correction), orange: evaluation",
    )


def plot_corrections_until_success(summary: Mapping[str, Any], path: Path) -> Path:
    """Histogram of corrections until success and success rate after k corrections per method
    (``summary`` of :func:`lfd_torch.policies.corrections_report.corrections_summary`)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    kmax = max((len(s["success_after_k"]) for s in summary["methods"].values()), default=1)
    for name, s in summary["methods"].items():
        after = list(s["success_after_k"])
        after += after[-1:] * (kmax - len(after))  # no further success after the last k
        a2.plot(np.arange(kmax), after, marker="o", label=name)
        h = s["corrections_until_success"]
        vals = [v for v in h if v is not None]
        if vals:
            a1.hist(
                vals,
                bins=np.arange(-0.5, max(vals) + 1.5, 1.0),
                alpha=0.5,
                label=f"{name} ({len(vals)}/{len(h)} sets)",
            )
    a1.set_xlabel("corrections (re-demonstrations) until the first collision-free success")
    a1.set_ylabel("demonstration sets")
    a2.set_xlabel("k")
    a2.set_ylabel("fraction of sets succeeded after <= k")
    a2.set_ylim(-0.02, 1.02)
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    return save_figure(fig, path, "corrections until success")


_TP_LABELS = ("p_T,x [mm]", "p_T,y [mm]", "p_T,z [mm]", "2 eta_x [deg]", "2 eta_y [deg]", "2 eta_z [deg]")
#: display scale of the TP variables [p_T (m -> mm), eta (half-angle rad -> rotation deg)]
_TP_SCALE = np.array([1000.0] * 3 + [2 * 180.0 / np.pi] * 3)
_IDENTITY = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def _tp_local(policy: Any, tp: Any, n: int = 400) -> np.ndarray:
    """TP-GMR of ``tp`` in the target frame itself: (n, 6) ``[p_T, eta]`` over x in [0, 1]."""
    return policy.reference(n, *_IDENTITY, tp=tp)


def plot_tp_target_frame(policy: Any, path: Path) -> Path:
    """Fig. 4 / 6 for the TP variant: per target-frame variable (``p_T`` in mm, the rotation ``2 eta``
    in deg) against x, the aligned demonstrations (grey), the fitted Gaussians' 2-sigma ellipses (red),
    the added correction Gaussians (blue, centre starred), TP-GMR before the corrections (dashed) and
    after (purple; thin: after each intermediate correction). Top row: all of x; bottom row: x~ +- 0.1
    around the corrections (the whole x when there are none)."""
    tp0, tp = policy.tp_history[0], policy.tp
    k0 = tp0.n_components
    means = tp.means[0].detach().numpy()  # (K, 7) frame-local
    covs = tp.covariances[0].detach().numpy()
    xs = np.linspace(0.0, 1.0, 400)
    refs = [_tp_local(policy, m) for m in policy.tp_history]
    xt = [float(m[0]) for m in means[k0:]]
    lo, hi = (max(0.0, min(xt) - 0.1), min(1.0, max(xt) + 0.1)) if xt else (0.0, 1.0)
    fig, axes = plt.subplots(2, 6, figsize=(24, 7.5))
    for row in range(2):
        for j in range(6):
            ax, sc = axes[row, j], _TP_SCALE[j]
            for d in policy.data_x:
                ax.plot(d[:, 0], d[:, j + 1] * sc, color="0.75", lw=0.7)
            S = np.diag([1.0, sc])
            for k in range(means.shape[0]):
                sub = S @ covs[k][np.ix_([0, j + 1], [0, j + 1])] @ S
                added = k >= k0
                _ellipse(ax, means[k, [0, j + 1]] * [1.0, sc], sub, "tab:blue" if added else "tab:red",
                         1.6 if added else 1.0)  # fmt: skip
                if added:
                    ax.plot(means[k, 0], means[k, j + 1] * sc, "b*", ms=9)
            ax.plot(xs, refs[0][:, j] * sc, "k--", lw=1.0, label="TP-GMR before")
            for r in refs[1:-1]:
                ax.plot(xs, r[:, j] * sc, color="tab:purple", lw=0.6, alpha=0.5)
            if len(refs) > 1:
                ax.plot(xs, refs[-1][:, j] * sc, color="tab:purple", lw=1.4, label="TP-GMR after")
            if row == 1:
                ax.set_xlim(lo, hi)
                inside = [d[(d[:, 0] >= lo) & (d[:, 0] <= hi), j + 1] * sc for d in policy.data_x]
                inside += [r[(xs >= lo) & (xs <= hi), j] * sc for r in refs]
                v = np.concatenate([a for a in inside if a.size] or [np.zeros(1)])
                pad = 0.15 * max(float(np.ptp(v)), 1e-3)
                ax.set_ylim(float(v.min()) - pad, float(v.max()) + pad)
            ax.set_xlabel("decaying variable x")
            ax.set_ylabel(_TP_LABELS[j])
    axes[0, 0].legend(fontsize=7)
    n = len(policy.corrections)
    title = (
        f"{policy.name}: target-frame GMM (red: K = {k0} by BIC, blue: {tp.n_components - k0} added) "
        f"and TP-GMR before (dashed) / after {n} correction(s); bottom: zoom on the corrections"
    )
    return save_figure(fig, path, title)


def plot_tp_cartesian(policy: Any, traces: Mapping[str, Sequence[Any]], path: Path) -> Path:
    """Fig. 8 for the TP variant. Left and middle, the target frame (EE position relative to the
    receptacle's EE goal pose, mm): TP-GMR before (dashed) / after (purple), the training roll-outs
    (viridis, x: where each corrected one stopped), the added Gaussians' centres (blue stars; red: a wrong
    correction). Right, the world frame at the first moved receptacle of the evaluation
    (``insert_rotate_novel_target``): the TP-GMR before / after mapped to it, the corrections carried
    over with it, the executed roll-out there (orange), and the demonstrated pose's TP-GMR after (grey)."""
    from lfd_torch.policies.corrections_tp import target_to_pose

    tp0, tp = policy.tp_history[0], policy.tp
    k0 = tp0.n_components
    loc = tp.means[0].detach().numpy()[k0:]  # (C, 7) the corrections in the target frame
    wrong = [bool(ev.wrong) for ev in policy.corrections]
    before, after = _tp_local(policy, tp0), _tp_local(policy, tp)
    fig = plt.figure(figsize=(17, 5.5))
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    ax2 = fig.add_subplot(1, 3, 2)
    axw = fig.add_subplot(1, 3, 3, projection="3d")
    cmap = plt.get_cmap("viridis")
    n = len(policy.train_ee_target)
    for i, ee in enumerate(policy.train_ee_target):
        c, e = cmap(i / max(1, n - 1)), np.asarray(ee) * 1000
        ax3.plot(*e.T, color=c, lw=1.0, label=f"train {i}")
        ax2.plot(e[:, 0], e[:, 2], color=c, lw=1.0)
        if i < len(policy.corrections):  # a corrected roll-out: where it stopped
            ax3.scatter(*e[-1], marker="x", color=c, s=30)
            ax2.scatter(e[-1, 0], e[-1, 2], marker="x", color=c, s=30)
    for ref, style in ((before, dict(color="k", ls="--", lw=1.0)), (after, dict(color="tab:purple", lw=1.4))):
        r = ref[:, :3] * 1000
        ax3.plot(*r.T, **style)
        ax2.plot(r[:, 0], r[:, 2], **style)
    for m, w in zip(loc, wrong, strict=True):
        c = "tab:red" if w else "tab:blue"
        ax3.scatter(*(m[1:4] * 1000), marker="*", color=c, s=80)
        ax2.scatter(m[1] * 1000, m[3] * 1000, marker="*", color=c, s=80)
    ax3.set_xlabel("x_T [mm]")
    ax3.set_ylabel("y_T [mm]")
    ax3.set_zlabel("z_T [mm]")
    ax3.invert_zaxis()
    ax3.set_title("target frame (the EE goal pose; z_T along the tool, down)")
    ax2.set_xlabel("x_T [mm]")
    ax2.set_ylabel("z_T [mm] (the tool axis: down in the world, drawn down)")
    # the side view spans the last 12 mm of the insertion and every correction
    z_lo = min([-12.0, *(float(m[3]) * 1000 - 3.0 for m in loc)])
    x_hw = max([2.5, *(abs(float(m[1])) * 1000 + 1.0 for m in loc)])
    clearance = getattr(getattr(policy._env, "bayonet", None), "clearance", None)
    if clearance is not None:  # the receptacle the policy last ran in (the bore's lateral play)
        for sgn in (-1, 1):
            ax2.axvline(sgn * clearance * 1000, color="0.5", ls=":", lw=0.8)
    ax2.set_xlim(-x_hw, x_hw)
    ax2.set_ylim(z_lo, 3)
    ax2.invert_yaxis()
    ax2.set_title(
        f"target frame, side view of the last {-z_lo:.0f} mm"
        + ("" if clearance is None else f" (dotted: +-{clearance * 1000:.1f} mm clearance)"),
        fontsize=9,
    )
    ax3.legend(fontsize=6)
    moved = next((t for t in traces.get("insert_rotate_novel_target", ()) if "goal_pos" in t.data), None)
    if moved is not None:
        gp, gq = moved.data["goal_pos"], moved.data["goal_quat"]
        for model, style in ((tp0, dict(color="k", ls="--", lw=1.0)), (tp, dict(color="tab:purple", lw=1.4))):
            axw.plot(*(policy.reference(400, gp, gq, tp=model)[:, :3] * 1000).T, **style)
        if len(loc):
            pw, _ = target_to_pose(loc[:, 1:4], loc[:, 4:], gp, gq)
            for p, w in zip(pw, wrong, strict=True):
                axw.scatter(*(p * 1000), marker="*", color="tab:red" if w else "tab:blue", s=80)
        axw.plot(*(np.asarray(moved.executed) * 1000).T, color="tab:orange", lw=1.0)
        demo = next((t for t in traces.get("insert_rotate_start", ()) if "goal_pos" in t.data), None)
        if demo is not None:
            axw.plot(
                *(policy.reference(400, demo.data["goal_pos"], demo.data["goal_quat"])[:, :3] * 1000).T,
                color="0.6", lw=1.0,
            )  # fmt: skip
        ok = "succeeded" if moved.record.success else f"failed: {moved.record.failure_reason}"
        axw.set_title(f"world, receptacle moved ({ok})", fontsize=9)
    else:
        axw.set_title("world: no moved-receptacle episode in this run", fontsize=9)
    axw.set_xlabel("x [mm]")
    axw.set_ylabel("y [mm]")
    axw.set_zlabel("z [mm]")
    return save_figure(
        fig,
        path,
        f"{policy.name}: EE position; stars: the {len(loc)} correction(s) (red: wrong), x: where a "
        "corrected roll-out stopped, dashed / purple: TP-GMR before / after, orange: a roll-out at the "
        "moved receptacle",
    )


def plot_sensitivity(summary: Mapping[str, Any], path: Path) -> Path:
    """One panel per parameter of the sensitivity study: corrections until success (mean ± sd over
    the sets that succeeded) against the parameter's value, each point annotated with the sets that
    never succeeded and the evaluation success (``summary`` of
    :func:`lfd_torch.policies.corrections_report.sensitivity_summary`)."""
    from lfd_torch.policies.corrections_report import _value_label

    params = list(summary["parameters"].items())
    n = len(params)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, (param, entries) in zip(axes.flat, params, strict=False):
        labels = [_value_label(e["value"]) for e in entries]
        xs = np.arange(len(entries))
        means = np.array([e["mean_sd"][0] for e in entries], float)
        sds = np.array([e["mean_sd"][1] for e in entries], float)
        colors = ["tab:red" if e["method"] == summary["reference"] else "tab:blue" for e in entries]
        for x, m, sd, c in zip(xs, means, sds, colors, strict=True):
            if np.isfinite(m):
                ax.errorbar([x], [m], yerr=[sd], fmt="o", color=c, capsize=4)
        top = np.nanmax(np.where(np.isfinite(means + sds), means + sds, 0.0)) if len(entries) else 1.0
        for x, e in zip(xs, entries, strict=True):
            ok, n_ev = e["eval_success"]
            ax.annotate(
                f"never {e['never']}/{e['sets']}\neval {ok}/{n_ev}",
                (x, top + 0.3),
                ha="center",
                va="bottom",
                fontsize=7,
            )
        ax.set_xticks(xs, labels, fontsize=7, rotation=15 if max(map(len, labels)) > 8 else 0)
        ax.set_xlim(-0.6, len(entries) - 0.4)
        ax.set_ylim(-0.3, top + 1.6)
        ax.set_title(f"{param} ({entries[0]['sets'] if entries else 0} sets)", fontsize=9)
        ax.set_ylabel("corrections until success\n(sets that succeeded)", fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    return save_figure(fig, path, f"sensitivity, one parameter at a time around {summary['reference']} (red)")
