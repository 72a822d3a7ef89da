"""Plots of a run (seed 000 Figs. 8, 9, 12): Gaussians as ellipsoids over the demonstrations,
demonstrated vs generated (and executed) position trajectories; and learning curves over seeds from
the training records (seed 003 Fig. 6: episode return and success rate against training episodes).

Ellipsoids need the policy's Gaussians. A policy that has them implements the optional hook

    policy.component_views() -> list[ComponentView]

one view per (model, frame) pair, e.g. the approaching policy in the initial and the pre-assembly
frame (Fig. 8 a-b). Each ellipsoid has semi-axes along the covariance's eigenvectors with lengths
the square roots of its eigenvalues (Fig. 8's convention). Without the hook,
:func:`component_views_of` looks for trajectory models among the policy's attributes (objects with a
fitted ``tpgmm`` of ``[t, x, y, z]`` -- means (J, K, 4), covariances (J, K, 4, 4) -- ``X_frames``
(J, M, N, 4) and ``frame_names``, as :class:`lfd_torch.policies.position.TrajectoryModel`); with
neither, the ellipsoid figure is skipped and the run's results say so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

__all__ = [
    "ComponentView",
    "component_views_of",
    "plot_ellipsoids",
    "plot_trajectories",
    "plot_learning_curves",
    "save_figure",
    "ellipsoid_surface",
    "draw_outlines",
    "draw_trajectories",
    "outlines_in_frame",
    "orientation_in_frame",
    "set_equal_3d",
]


@dataclass
class ComponentView:
    """Gaussians of one model seen in one frame, with the demonstrations in that frame.

    :ivar title: e.g. ``"approaching / initial frame"``.
    :ivar means: (K, 3) position means in the frame. :ivar covariances: (K, 3, 3).
    :ivar demos: position trajectories (T_i, 3) of the demonstrations in the frame.
    """

    title: str
    means: Any
    covariances: Any
    demos: Sequence[Any]


def save_figure(fig: Any, path: str | Path, title: str = "", dpi: int = 110) -> Path:
    """Title, tight layout, write ``path`` (PNG, ``dpi``; parent folders made), close the figure;
    returns the path. Every plot of the package goes through here."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().double().numpy()
    return np.asarray(x, dtype=np.float64)


def _trajectory_model_views(name: str, model: Any) -> list[ComponentView]:
    tp = model.tpgmm
    means, covs = _np(tp.means), _np(tp.covariances)
    xf = _np(model.X_frames)
    if means.ndim != 3 or means.shape[-1] != 4:  # batched or not [t, x, y, z]: not drawn
        return []
    views = []
    for j, frame in enumerate(model.frame_names):
        views.append(
            ComponentView(
                f"{name} / {frame} frame (K={means.shape[1]})",
                means[j, :, 1:4],
                covs[j, :, 1:4, 1:4],
                [xf[j, m, :, 1:4] for m in range(xf.shape[1])],
            )
        )
    return views


def component_views_of(policy: Any) -> list[ComponentView] | None:
    """The Gaussians of a fitted policy to draw (module docstring); None when it exposes none."""
    hook = getattr(policy, "component_views", None)
    if callable(hook):
        return list(hook())
    views: list[ComponentView] = []
    for name, value in vars(policy).items():
        if (
            getattr(value, "tpgmm", None) is not None
            and hasattr(value, "X_frames")
            and hasattr(value, "frame_names")
        ):
            views += _trajectory_model_views(name, value)
    return views or None


def ellipsoid_surface(mean: Any, cov: Any, n: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface (x, y, z), each (n, n), of the 1-sigma ellipsoid of ``N(mean, cov)`` (3-D)."""
    mean, cov = _np(mean), _np(cov)
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    radii = np.sqrt(np.clip(vals, 0.0, None))
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    pts = sphere @ (vecs * radii).T + mean
    return pts[..., 0], pts[..., 1], pts[..., 2]


#: line styles of the fixture outlines (drawn in black, one style per label, so that they cannot be
#: mistaken for the coloured trajectories)
OUTLINE_STYLES = ("-", "--", ":", "-.")


def set_equal_3d(ax: Any, points: Sequence[Any], min_span: float = 1e-3) -> None:
    """Equal axis scaling on a 3-D axes: a cube around all ``points`` (each (..., 3)), at least
    ``min_span`` [m] wide, and a cubic box."""
    pts = [_np(p).reshape(-1, 3) for p in points if _np(p).size]
    if not pts:
        return
    allp = np.concatenate(pts)
    lo, hi = allp.min(0), allp.max(0)
    ctr, half = (lo + hi) / 2, max(float((hi - lo).max()), min_span) / 2
    ax.set_xlim(ctr[0] - half, ctr[0] + half)
    ax.set_ylim(ctr[1] - half, ctr[1] + half)
    ax.set_zlim(ctr[2] - half, ctr[2] + half)
    ax.set_box_aspect((1, 1, 1))
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # equal spans: the same few ticks on each
        axis.set_major_locator(MaxNLocator(4))


def draw_outlines(ax: Any, outlines: Sequence[tuple[str, Any]], *, legend: str | None = "upper left") -> None:
    """Draw ``(label, (K, 2) or (K, 3) polyline)`` outlines (e.g. where the part cannot go) in black,
    one line style per label; a legend at ``legend`` (None: none)."""
    styles: dict[str, str] = {}
    for label, line in outlines:
        line = _np(line)
        first = label not in styles
        ls = styles.setdefault(label, OUTLINE_STYLES[len(styles) % len(OUTLINE_STYLES)])
        ax.plot(*line.T, color="k", lw=1.2, ls=ls, label=label if first else None)
    if styles and legend:
        ax.legend(fontsize=7, loc=legend)


def outlines_in_frame(
    outlines: Sequence[tuple[str, Any]], position: Any, quaternion: Any
) -> list[tuple[str, np.ndarray]]:
    """World-frame ``(label, (K, 3))`` polylines expressed in the frame with world pose ``(position (3,),
    quaternion (4,) w-x-y-z)``: ``R^T (x - p)``."""
    from lfd_torch.geometry.quat_np import quat_to_matrix

    r = quat_to_matrix(_np(quaternion))
    p = _np(position)
    return [(label, (_np(line) - p) @ r) for label, line in outlines]


def orientation_in_frame(quaternions: Any, frame_quaternion: Any) -> np.ndarray:
    """Orientations ``(T, 4)`` (w, x, y, z, world frame) relative to a frame's orientation (4,):
    ``q_f^-1 * q``, each on the hemisphere ``w >= 0`` (so ``q`` and ``-q`` give the same curve, and the
    frame's own orientation reads ``[1, 0, 0, 0]``, as in seed 000 Figs. 10 and 13)."""
    from lfd_torch.geometry.quat_np import quat_conj, quat_mul

    q = quat_mul(quat_conj(_np(frame_quaternion)), _np(quaternions))
    return np.where(q[..., :1] < 0, -q, q)


def plot_ellipsoids(
    views: Sequence[ComponentView],
    path: str | Path,
    title: str = "",
    *,
    outlines: Sequence[Sequence[tuple[str, Any]]] | None = None,
    dpi: int = 110,
) -> Path:
    """One 3-D panel per view: demonstrations grey, Gaussians as coloured ellipsoids (Fig. 8), with
    equal axis scaling (:func:`set_equal_3d` over the demonstrations, the ellipsoids and the outlines).
    ``outlines``: per view, ``(label, (K, 3))`` polylines in that view's frame (e.g. the fixture around
    the goal, :func:`outlines_in_frame`); ``[]`` for none."""
    n = max(1, len(views))
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    if outlines is not None and len(outlines) != len(views):
        raise ValueError(f"outlines: one list per view expected ({len(views)}), got {len(outlines)}")
    fig = plt.figure(figsize=(5.5 * cols, 4.5 * rows))
    for i, view in enumerate(views):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        pts: list[np.ndarray] = []
        for d in view.demos:
            d = _np(d)
            pts.append(d)
            ax.plot(d[:, 0], d[:, 1], d[:, 2], color="0.6", lw=0.8)
        means, covs = _np(view.means), _np(view.covariances)
        colors = plt.cm.tab20(np.linspace(0, 1, max(len(means), 1)))
        for k in range(len(means)):
            x, y, z = ellipsoid_surface(means[k], covs[k])
            pts.append(np.stack([x, y, z], -1))
            ax.plot_surface(x, y, z, color=colors[k], alpha=0.35, linewidth=0)
            ax.scatter(*means[k], color=colors[k], s=8)
        if outlines is not None and outlines[i]:
            draw_outlines(ax, outlines[i], legend="upper left")
            pts += [_np(line) for _, line in outlines[i]]
        set_equal_3d(ax, pts)
        ax.set_title(view.title, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    return save_figure(fig, path, title, dpi=dpi)


def draw_trajectories(
    ax: Any,
    ax2: Any,
    demos: Sequence[Any],
    generated: Sequence[Any],
    *,
    executed: Sequence[Any] = (),
    outlines: Sequence[tuple[str, Any]] = (),
    outline_y: float | None = None,
    frames: Sequence[tuple[Any, Any]] = (),
    window: tuple[float, float, float, float] | None = None,
    frame_size: float = 0.02,
) -> None:
    """The two panels of Figs. 9 and 12 on given axes: ``ax`` (3-D) the whole task, ``ax2`` (2-D) x-z.

    Demonstrations (T_i, 3) grey, generated (coloured, solid, ``*`` start and ``o`` end) and executed
    (same colour, dashed) positions. ``outlines``: ``(label, (K, 2) x-z polyline)`` drawn in black in
    ``ax2`` and, with ``outline_y``, in ``ax`` in the plane ``y = outline_y``. ``frames``: ``(position (3,),
    quaternion (4,))`` poses (e.g. the initial and goal frames) drawn in ``ax`` as x / y / z axes (red,
    green, blue) of ``frame_size`` [m]. ``window``: ``(x_lo, x_hi, z_lo, z_hi)`` of ``ax2``. Both panels
    have equal axis scaling.
    """
    from lfd_torch.geometry.quat_np import quat_to_matrix

    pts = []
    for d in demos:
        d = _np(d)
        pts.append(d)
        ax.plot(d[:, 0], d[:, 1], d[:, 2], color="0.65", lw=0.8)
        ax2.plot(d[:, 0], d[:, 2], color="0.65", lw=0.8)
    colors = plt.cm.tab10(np.arange(max(len(generated), len(executed), 1)) % 10)
    for i, g in enumerate(generated):
        g = _np(g)
        if not len(g):
            continue
        pts.append(g)
        ax.plot(g[:, 0], g[:, 1], g[:, 2], color=colors[i], lw=1.3)
        ax.scatter(*g[0], marker="*", color=colors[i], s=40)
        ax.scatter(*g[-1], marker="o", facecolors="none", edgecolors=colors[i], s=30)
        ax2.plot(g[:, 0], g[:, 2], color=colors[i], lw=1.3)
        ax2.scatter(g[-1, 0], g[-1, 2], marker="o", facecolors="none", edgecolors=colors[i], s=30)
    for i, e in enumerate(executed):
        e = _np(e)
        if not len(e):
            continue
        pts.append(e)
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color=colors[i % len(colors)], lw=0.8, ls="--")
        ax2.plot(e[:, 0], e[:, 2], color=colors[i % len(colors)], lw=0.8, ls="--")
    draw_outlines(ax2, outlines, legend="upper right")
    if outline_y is not None and outlines:
        lines3 = [
            (lab, np.c_[_np(line)[:, 0], np.full(len(line), outline_y), _np(line)[:, 1]])
            for lab, line in outlines
        ]
        draw_outlines(ax, lines3, legend=None)
        pts += [line for _, line in lines3]
    for position, quaternion in frames:
        p, r = _np(position), quat_to_matrix(_np(quaternion))
        for k, colour in enumerate(("r", "g", "b")):
            tip = p + frame_size * r[:, k]
            ax.plot(*np.c_[p, tip], color=colour, lw=1.0)
        pts.append(p)
    set_equal_3d(ax, pts)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if window is not None:
        ax2.set_xlim(window[0], window[1])
        ax2.set_ylim(window[2], window[3])
    ax2.set_aspect("equal", adjustable="box")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("z [m]")


def plot_trajectories(
    demos: Sequence[Any],
    generated: Sequence[Any],
    path: str | Path,
    *,
    executed: Sequence[Any] = (),
    goal: Any | None = None,
    title: str = "",
    zoom_radius: float = 0.04,
    outlines: Sequence[tuple[str, Any]] = (),
) -> Path:
    """Demonstrated (grey) vs generated (coloured, solid) and executed (dashed) positions (Figs. 9, 12).

    Left: the whole task in 3-D, ``*`` start and ``o`` end of every generated trajectory. Right: x-z
    view around ``goal`` (the assembling phase), ``zoom_radius`` [m] around it. Both with equal axis
    scaling (:func:`draw_trajectories`). ``outlines``: ``(label, (K, 2) x-z polyline)`` drawn in black in
    the right panel and, in the plane through ``goal``, in the left one, in the plot's coordinates (e.g.
    where the part cannot go, :meth:`PCBInsertionEnv.cspace_outlines_xz` shifted to the end-effector).
    """
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    window = None
    if goal is not None:
        gx = _np(goal)
        window = (
            gx[0] - 2 * zoom_radius,
            gx[0] + zoom_radius,
            gx[2] - 0.5 * zoom_radius,
            gx[2] + zoom_radius,
        )
    draw_trajectories(
        ax,
        ax2,
        demos,
        generated,
        executed=executed,
        outlines=outlines,
        outline_y=None if goal is None else float(_np(goal)[1]),
        window=window,
    )
    ax.set_title("whole task (grey: demonstrations, solid: generated, dashed: executed)", fontsize=8)
    ax2.set_title("around the goal (assembling phase), x-z, equal scale", fontsize=8)
    return save_figure(fig, path, title)


def plot_learning_curves(
    episodes: Sequence[dict[str, Any]],
    path: str | Path,
    *,
    window: int = 10,
    threshold: float | None = 0.9,
    title: str = "",
) -> Path:
    """Episode return and success rate against the training episode, per method: the mean over seeds
    (line) and the sample standard deviation (band; none for one seed). Success is the moving rate
    over the last ``window`` episodes; ``threshold`` draws the success criterion.

    :param episodes: record dicts (schema 2; only ``stage="train"`` ones are used, in order).
    """
    from lfd_torch.eval.compare import learning_curves

    panels = (
        ("return", learning_curves(list(episodes), "return", 1), "episode return"),
        ("success", learning_curves(list(episodes), "success", window), f"success rate (last {window})"),
    )
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (_, curves, label) in zip(axes, panels, strict=True):
        for i, (method, (x, ys)) in enumerate(sorted(curves.items())):
            y = np.asarray(ys, float)
            n = np.sum(np.isfinite(y), axis=0)
            mean = np.nanmean(np.where(np.isfinite(y), y, np.nan), axis=0)
            color = plt.cm.tab10(i % 10)
            ax.plot(x, mean, color=color, lw=1.4, label=f"{method} ({y.shape[0]} seeds)")
            if y.shape[0] > 1:
                sd = np.array(
                    [np.std(c[np.isfinite(c)], ddof=1) if k > 1 else 0.0 for c, k in zip(y.T, n, strict=True)]
                )
                ax.fill_between(x, mean - sd, mean + sd, color=color, alpha=0.2, lw=0)
        if label.startswith("success") and threshold is not None:
            ax.axhline(threshold, color="0.4", ls=":", lw=1)
        ax.set_xlabel("training episode")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    return save_figure(fig, path, title)
