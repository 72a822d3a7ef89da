"""Figures of the trunk experiments in the style of seed 004 Fig. 2 (point to point) and Fig. 3 (tracking):
task frames as cones, the product-of-frames Gaussians as ellipsoids, the reproduced path with the
end-effector's orientation as arrows (its z axis) along it."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lfd_torch.eval.plots import ellipsoid_surface, save_figure
from lfd_torch.geometry.quat_np import quat_to_matrix

__all__ = ["plot_reach_figure", "plot_track_figure", "plot_tracking_errors", "draw_cone"]


def draw_cone(
    ax: Any,
    p: np.ndarray,
    q: np.ndarray,
    length: float = 0.06,
    radius: float = 0.02,
    color: Any = "0.5",
    alpha: float = 0.6,
) -> None:
    """A cone at ``p`` opening along the z axis of the orientation ``q`` (a task frame, Fig. 2's
    grey cones)."""
    R = quat_to_matrix(np.asarray(q, float))
    u = np.linspace(0, 2 * np.pi, 16)
    h = np.linspace(0, 1, 4)
    U, H = np.meshgrid(u, h)
    local = np.stack([radius * H * np.cos(U), radius * H * np.sin(U), -length * (1 - H)], -1)
    pts = local @ R.T + np.asarray(p, float)
    ax.plot_surface(pts[..., 0], pts[..., 1], pts[..., 2], color=color, alpha=alpha, linewidth=0)


def _arrows(
    ax: Any, p: np.ndarray, q: np.ndarray, every: int, color: str = "tab:blue", length: float = 0.05
) -> None:
    idx = np.arange(0, len(p), max(1, every))
    z = np.stack([quat_to_matrix(q[i])[:, 2] for i in idx])
    ax.quiver(
        p[idx, 0], p[idx, 1], p[idx, 2], z[:, 0], z[:, 1], z[:, 2], length=length, color=color, linewidth=0.8
    )


def _equal(ax: Any, pts: np.ndarray) -> None:
    c = (pts.max(0) + pts.min(0)) / 2
    r = (pts.max(0) - pts.min(0)).max() / 2 + 0.03
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def plot_reach_figure(
    policy: Any, data: Sequence[dict[str, Any]], path: Path, title: str = "", n: int = 3
) -> Path:
    """Fig. 2: per episode (up to ``n``) the demonstrations (grey), the frames (cones: start light, goal
    dark), the Gaussians the model combines (green ellipsoids: eq. 3's fused ones, or each frame's for
    ``fusion="outputs"``; the title says which), the reproduced path (black) with orientation arrows."""
    import matplotlib.pyplot as plt

    data = list(data)[:n]
    fig = plt.figure(figsize=(5.2 * len(data), 4.8))
    for i, d in enumerate(data):
        ax = fig.add_subplot(1, len(data), i + 1, projection="3d")
        pts = [d["executed_p"]]
        for demo in getattr(policy, "_demos_world", []):
            ax.plot(demo[:, 0], demo[:, 1], demo[:, 2], color="0.7", lw=0.7)
            pts.append(demo)
        fp, fq = d["frames"]
        for j, col in enumerate(("0.75", "0.35")):
            draw_cone(ax, fp[j], fq[j], color=col)
        m, c = d["gaussians"]
        for k in range(len(m)):
            x, y, z = ellipsoid_surface(m[k], c[k])
            ax.plot_surface(x, y, z, color="tab:green", alpha=0.25, linewidth=0)
        e = d["executed_p"]
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color="k", lw=1.4, label="reproduced")
        ax.plot(*d["generated"].T, color="tab:orange", lw=0.8, ls="--", label="reference (eq. 1-2)")
        _arrows(ax, e, d["executed_q"], max(1, len(e) // 12))
        _equal(ax, np.concatenate(pts))
        label = d.get("gaussians_label", "fused Gaussians (eq. 3)")
        ax.set_title(f"episode {i}; green: {label}", fontsize=8)
        if i == 0:
            ax.legend(fontsize=7, loc="upper left")
    return save_figure(fig, path, title)


def plot_track_figure(
    policy: Any, data: Sequence[dict[str, Any]], path: Path, title: str = "", n: int = 3
) -> Path:
    """Fig. 3: the cup's poses (cones, grey getting darker towards the end), the EE path (black) with
    orientation arrows (blue) and the cup path (red)."""
    import matplotlib.pyplot as plt

    data = list(data)[:n]
    fig = plt.figure(figsize=(5.2 * len(data), 4.8))
    for i, d in enumerate(data):
        ax = fig.add_subplot(1, len(data), i + 1, projection="3d")
        cp, cq = d["cup"]
        idx = np.linspace(0, len(cp) - 1, 8).astype(int)
        for r, k in enumerate(idx):
            g = 0.8 - 0.6 * r / max(1, len(idx) - 1)
            draw_cone(ax, cp[k], cq[k], color=(g, g, g))
        ax.plot(cp[:, 0], cp[:, 1], cp[:, 2], color="tab:red", lw=0.8, label="cup")
        e = d["executed_p"]
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color="k", lw=1.4, label="end-effector")
        _arrows(ax, e, d["executed_q"], max(1, len(e) // 15))
        _equal(ax, np.concatenate([cp, e]))
        ax.set_title(f"episode {i}", fontsize=9)
        if i == 0:
            ax.legend(fontsize=7, loc="upper left")
    return save_figure(fig, path, title)


def plot_tracking_errors(data: Sequence[dict[str, Any]], path: Path, title: str = "") -> Path:
    """Position and orientation tracking error over time, one line per episode."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for d in data:
        e = np.asarray(d.get("tracking_errors", np.zeros((0, 2))))
        if len(e) == 0:
            continue
        t = np.arange(len(e)) * 0.02
        axes[0].plot(t, 100 * e[:, 0], lw=0.8)
        axes[1].plot(t, e[:, 1], lw=0.8)
    axes[0].set_ylabel("position error [cm]")
    axes[1].set_ylabel("orientation error [deg]")
    for a in axes:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
    return save_figure(fig, path, title)
