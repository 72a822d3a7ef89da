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


def save_figure(fig: Any, path: str | Path, title: str = "") -> Path:
    """Title, tight layout, write ``path`` (PNG, 110 dpi; parent folders made), close the figure;
    returns the path. Every plot of the package goes through here."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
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


def plot_ellipsoids(views: Sequence[ComponentView], path: str | Path, title: str = "") -> Path:
    """One 3-D panel per view: demonstrations grey, Gaussians as coloured ellipsoids (Fig. 8)."""
    n = max(1, len(views))
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(5.5 * cols, 4.5 * rows))
    for i, view in enumerate(views):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        for d in view.demos:
            d = _np(d)
            ax.plot(d[:, 0], d[:, 1], d[:, 2], color="0.6", lw=0.8)
        means, covs = _np(view.means), _np(view.covariances)
        colors = plt.cm.tab20(np.linspace(0, 1, max(len(means), 1)))
        for k in range(len(means)):
            x, y, z = ellipsoid_surface(means[k], covs[k])
            ax.plot_surface(x, y, z, color=colors[k], alpha=0.35, linewidth=0)
            ax.scatter(*means[k], color=colors[k], s=8)
        ax.set_title(view.title, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    return save_figure(fig, path, title)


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
    scaling. ``outlines``: ``(label, (K, 2) x-z polyline)`` drawn in the right panel in the plot's
    coordinates (e.g. where the part cannot go, :meth:`PCBInsertionEnv.cspace_outlines_xz` shifted
    to the end-effector).
    """
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    pts = []
    for d in demos:
        d = _np(d)
        pts.append(d)
        ax.plot(d[:, 0], d[:, 1], d[:, 2], color="0.65", lw=0.8)
        ax2.plot(d[:, 0], d[:, 2], color="0.65", lw=0.8)
    colors = plt.cm.tab10(np.arange(max(len(generated), 1)) % 10)
    for i, g in enumerate(generated):
        g = _np(g)
        pts.append(g)
        ax.plot(g[:, 0], g[:, 1], g[:, 2], color=colors[i], lw=1.3)
        ax.scatter(*g[0], marker="*", color=colors[i], s=40)
        ax.scatter(*g[-1], marker="o", facecolors="none", edgecolors=colors[i], s=30)
        ax2.plot(g[:, 0], g[:, 2], color=colors[i], lw=1.3)
    for i, e in enumerate(executed):
        e = _np(e)
        pts.append(e)
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color=colors[i % len(colors)], lw=0.8, ls="--")
        ax2.plot(e[:, 0], e[:, 2], color=colors[i % len(colors)], lw=0.8, ls="--")
    colours: dict[str, Any] = {}
    for label, line in outlines:
        line = _np(line)
        first = label not in colours
        colour = colours.setdefault(label, plt.cm.Dark2(len(colours) % 8))
        ax2.plot(line[:, 0], line[:, 1], color=colour, lw=1.6, label=label if first else None)
    if colours:
        ax2.legend(fontsize=7, loc="upper right")
    if pts:  # equal scaling in 3-D: a cube around the data
        allp = np.concatenate([p.reshape(-1, 3) for p in pts])
        lo, hi = allp.min(0), allp.max(0)
        ctr, span = (lo + hi) / 2, max(float((hi - lo).max()), 1e-3) / 2
        ax.set_xlim(ctr[0] - span, ctr[0] + span)
        ax.set_ylim(ctr[1] - span, ctr[1] + span)
        ax.set_zlim(ctr[2] - span, ctr[2] + span)
        ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("whole task (grey: demonstrations, solid: generated, dashed: executed)", fontsize=8)
    if goal is not None:
        gx = _np(goal)
        ax2.set_xlim(gx[0] - 2 * zoom_radius, gx[0] + zoom_radius)
        ax2.set_ylim(gx[2] - 0.5 * zoom_radius, gx[2] + zoom_radius)
    ax2.set_aspect("equal", adjustable="box")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("z [m]")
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
