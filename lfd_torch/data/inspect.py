"""Summaries of a LeRobot v3.0 dataset on disk (pure pyarrow / json; no lerobot import)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lfd_torch.data import _arrow
from lfd_torch.data.lerobot_import import read_lfd_meta

__all__ = ["inspect_lerobot", "format_summary"]


def inspect_lerobot(root: str | Path) -> dict[str, Any]:
    """Describe a dataset: version, fps, robot, features, episodes (index, length, task), tasks, stats.

    :return: a JSON-serialisable dict with keys ``root, codebase_version, fps, robot_type,
        total_episodes, total_frames, features, episodes, lengths, tasks, stats, lfd_torch``.
    """
    root = Path(root).expanduser()
    info = _arrow.read_info(root)
    tasks = _arrow.read_tasks(root)
    meta = _arrow.read_episodes_meta(
        root, ["episode_index", "length", "dataset_from_index", "dataset_to_index"]
    )
    lengths = meta.column("length").to_numpy()
    stats_path = root / _arrow.STATS_PATH
    stats = json.loads(stats_path.read_text()) if stats_path.is_file() else {}
    return {
        "root": str(root),
        "codebase_version": info.get("codebase_version"),
        "fps": info["fps"],
        "robot_type": info.get("robot_type"),
        "total_episodes": int(info.get("total_episodes", len(lengths))),
        "total_frames": int(info.get("total_frames", int(lengths.sum()))),
        "features": {
            k: {"dtype": ft["dtype"], "shape": list(ft["shape"]), "names": ft.get("names")}
            for k, ft in info["features"].items()
        },
        "episodes": [
            {"episode_index": int(e), "length": int(n), "from": int(a), "to": int(b)}
            for e, n, a, b in zip(
                meta.column("episode_index").to_numpy(),
                lengths,
                meta.column("dataset_from_index").to_numpy(),
                meta.column("dataset_to_index").to_numpy(),
                strict=True,
            )
        ],
        "lengths": {"min": int(lengths.min()), "max": int(lengths.max()), "mean": float(lengths.mean())}
        if len(lengths)
        else {},
        "tasks": [tasks[i] for i in sorted(tasks)],
        "stats": stats,
        "lfd_torch": read_lfd_meta(root),
    }


def _fmt(v: Any) -> str:
    a = np.asarray(v, dtype=float).ravel()
    if a.size > 8:
        return "[" + ", ".join(f"{x:.4g}" for x in a[:8]) + f", ... ({a.size})]"
    return "[" + ", ".join(f"{x:.4g}" for x in a) + "]"


def format_summary(summary: dict[str, Any], *, show_stats: bool = True, show_episodes: bool = False) -> str:
    """Human-readable text of :func:`inspect_lerobot`'s result."""
    s = summary
    lines = [
        f"dataset  {s['root']}",
        f"format   LeRobot {s['codebase_version']}, fps {s['fps']}, robot {s['robot_type']}",
        f"episodes {s['total_episodes']}, frames {s['total_frames']}, lengths {s['lengths']}",
        f"tasks    {s['tasks']}",
        "features:",
    ]
    for k, ft in s["features"].items():
        lines.append(f"  {k:<28} {ft['dtype']:<8} {tuple(ft['shape'])}")
    if show_episodes:
        lines.append("episodes:")
        for ep in s["episodes"]:
            lines.append(
                f"  {ep['episode_index']:>5}  length {ep['length']:>6}  rows [{ep['from']}, {ep['to']})"
            )
    if show_stats and s["stats"]:
        lines.append("stats (mean / std / min / max):")
        for k, st in s["stats"].items():
            if not isinstance(st, dict) or "mean" not in st:
                continue
            lines.append(f"  {k:<28} mean {_fmt(st['mean'])}")
            lines.append(f"  {'':<28} std  {_fmt(st['std'])}")
            lines.append(f"  {'':<28} min  {_fmt(st['min'])}  max {_fmt(st['max'])}")
    return "\n".join(lines)
