"""Plots of the RL experiments (seed 003): critic losses (Fig. 7), one episode's force / moment / depth
traces (Fig. 10). The learning curves over seeds (Fig. 6) are every method's, drawn by the compare step
from the ordered training records (:func:`lfd_torch.eval.plots.plot_learning_curves`).

Inputs are what the agents and the runner produce: training records (schema-2 dicts as written to
``results.json`` -- ``"return"``, ``"success"``, ``"stage"`` -- or ``EpisodeRecord`` objects with
``episode_return``), :attr:`lfd_torch.rl.sac.SAC.update_history` (per gradient step), and an episode
trace (:attr:`lfd_torch.rl.episodes.EpisodeTracker.last_trace`: ``time`` (T+1,), ``wrench`` (T+1, 6),
``depth`` (T+1,) [m], ``action`` (T, 5), ``reward`` (T,)).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lfd_torch.eval.plots import save_figure  # noqa: E402

__all__ = [
    "plot_critic_losses",
    "plot_episode_traces",
    "plot_evaluation_traces",
    "moving_average",
]


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), same length as ``x`` (T,)."""
    x = np.asarray(x, dtype=np.float64)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    c = np.cumsum(np.concatenate([[0.0], x]))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_critic_losses(
    histories: Mapping[str, Mapping[str, Sequence[float]]],
    path: str | Path,
    *,
    smooth: int = 50,
    title: str = "",
) -> Path:
    """Seed 003 Fig. 7: the Q1 and Q2 losses against gradient steps (log scale, trailing mean over
    ``smooth`` steps; the raw values faint).

    :param histories: ``{label: update_history}`` with ``q1_loss`` / ``q2_loss`` lists per gradient step
        (``0.5 * MSE`` is the critic loss, eq. 15: these are the two MSE terms).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    colors = plt.cm.tab10(np.arange(max(len(histories), 1)) % 10)
    for (label, h), c in zip(histories.items(), colors, strict=False):
        for ax, key in zip(axes, ("q1_loss", "q2_loss"), strict=True):
            y = np.asarray(h[key], dtype=np.float64)
            if y.size == 0:
                continue
            x = np.arange(1, y.size + 1)
            ax.plot(x, y, color=c, lw=0.4, alpha=0.25)
            ax.plot(x, moving_average(y, smooth), color=c, lw=1.4, label=label)
    for ax, name in zip(axes, ("Q1", "Q2"), strict=True):
        ax.set_yscale("log")
        ax.set_xlabel("training step")
        ax.set_title(f"{name} loss")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("MSE to the target")
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def plot_episode_traces(trace: Mapping[str, Any], path: str | Path, *, title: str = "") -> Path:
    """Seed 003 Fig. 10: one episode's contact force (a), moment (b), insertion depth (c) and its
    increment per step (d) against policy steps.

    :param trace: ``wrench`` (T+1, 6) [N, Nm] (hole frame, environment on part), ``depth`` (T+1,) [m].
    """
    w = np.asarray(trace["wrench"], dtype=np.float64)
    d = np.asarray(trace["depth"], dtype=np.float64)
    if w.ndim != 2 or w.shape[1] < 5 or d.shape != (w.shape[0],):
        raise ValueError(f"trace needs wrench (T+1, 6) and depth (T+1,), got {w.shape} and {d.shape}")
    k = np.arange(w.shape[0])
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for i, n in enumerate(("f_x", "f_y", "f_z")):
        ax[0, 0].plot(k, w[:, i], label=n)
    for i, n in zip((3, 4), ("m_x", "m_y"), strict=True):
        ax[0, 1].plot(k, w[:, i], label=n)
    ax[1, 0].plot(k, d * 1e3, color="k")
    ax[1, 1].bar(k[1:], np.diff(d) * 1e3, color="C0")
    ax[0, 0].set_ylabel("force [N]")
    ax[0, 1].set_ylabel("moment [Nm]")
    ax[1, 0].set_ylabel("z: insertion depth [mm]")
    ax[1, 1].set_ylabel("z increment per step [mm]")
    for a in ax.ravel():
        a.grid(alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("policy step")
    ax[0, 0].legend(fontsize=8)
    ax[0, 1].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def plot_evaluation_traces(traces: Mapping[str, Sequence[Any]], path: str | Path, method: str) -> list[Path]:
    """Fig. 10 of one evaluation episode of a run: of the kept episodes whose trace has ``wrench`` /
    ``depth``, the successful one with the most steps (seed 003 Fig. 10 shows a 5 deg insertion that
    jams and recovers), else the longest; ``[]`` when none has a trace.

    :param traces: per condition, the runner's :class:`~lfd_torch.eval.rollout.EpisodeTrace` s.
    """
    kept = [
        tr
        for trs in traces.values()
        for tr in trs
        if "wrench" in (getattr(tr, "data", {}) or {}) and len(tr.data.get("depth", ())) > 1
    ]
    if not kept:
        return []
    tr = max(kept, key=lambda t: (bool(t.record.success), int(t.record.n_steps)))
    r = tr.record
    title = (
        f"{method}, seed {r.seed}, {r.condition} episode {r.episode}"
        + (f" ({r.extras['group']})" if r.extras.get("group") else "")
        + f": {'success' if r.success else r.failure_reason} after {r.n_steps} steps"
    )
    return [plot_episode_traces(tr.data, path, title=title)]
