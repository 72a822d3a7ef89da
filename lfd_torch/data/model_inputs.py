"""Turn a :class:`~lfd_torch.data.DemonstrationSet` into what the models take.

- :func:`resample` / :func:`resample_demonstration`: a common length by linear interpolation over the
  normalised step index (slerp for quaternions). DTW alignment lives in :mod:`lfd_torch.align`.
- :func:`aligned_batch`: ``(B, L, D)`` tensors of chosen fields, optionally in a task frame, with a time
  column.
- :func:`split_phases`: one set per phase label.
- :func:`demonstration_in_frame` / :func:`project_points`: world quantities expressed in a pose's frame,
  ``p' = R^T (p - t)``.
- :func:`task_frame_params`: TP-GMM frames ``A`` (``D x D``, time row / column identity) and ``b``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import torch
from torch import Tensor

from lfd_torch.align.resample import resample as align_resample
from lfd_torch.data.demonstration import FRAME_FIELDS, Demonstration, DemonstrationSet, Pose
from lfd_torch.geometry.frames import frames_from_poses
from lfd_torch.geometry.quaternion import quat_conj, quat_make_continuous, quat_mul, quat_slerp

__all__ = [
    "AlignedBatch",
    "aligned_batch",
    "demonstration_in_frame",
    "project_points",
    "resample",
    "resample_demonstration",
    "resample_quaternions",
    "split_phases",
    "task_frame_params",
]


def _grid(n: int, length: int, dtype: torch.dtype, device: torch.device) -> tuple[Tensor, Tensor, Tensor]:
    u = torch.linspace(0, n - 1, length, dtype=torch.float64, device=device)
    i0 = u.floor().long().clamp(max=max(n - 2, 0))
    w = (u - i0.double()).clamp(0, 1).to(dtype)
    i1 = (i0 + 1).clamp(max=n - 1)
    return i0, i1, w


def resample(values: Tensor, length: int) -> Tensor:
    """Linearly resample a sequence to ``length`` steps, keeping its first and last values.

    :param values: ``(T, ...)`` floating tensor sampled uniformly in time.
    :param length: ``L >= 1`` (``L = 1`` returns the first value).
    :return: ``(L, ...)`` (:func:`lfd_torch.align.resample` over the flattened trailing dims).
    """
    if length < 1:
        raise ValueError(f"resample: length must be >= 1, got {length}")
    flat = values.reshape(values.shape[0], -1)
    return align_resample(flat, length).reshape(length, *values.shape[1:])


def resample_quaternions(q: Tensor, length: int) -> Tensor:
    """Resample ``(T, 4)`` unit quaternions to ``(L, 4)`` by slerp between neighbouring steps."""
    n = q.shape[0]
    if n == 1 or length == 1:
        return q[:1].expand(length, 4).clone()
    i0, i1, w = _grid(n, length, q.dtype, q.device)
    return quat_make_continuous(quat_slerp(q[i0], q[i1], w))


def resample_demonstration(demo: Demonstration, length: int) -> Demonstration:
    """A copy of ``demo`` resampled to ``length`` steps.

    Float fields are interpolated linearly, ``ee_quaternion`` by slerp, ``timestamps`` become evenly
    spaced between the first and last timestamp; ``phase`` takes the label of the nearest earlier step,
    ``done`` is True only on the last step if it was on the original last step. Frames, success and task
    are kept.
    """
    if length < 1:
        raise ValueError(f"resample_demonstration: length must be >= 1, got {length}")
    ts = demo.timestamps.double()
    new_ts = (
        torch.linspace(float(ts[0]), float(ts[-1]), length, dtype=torch.float64) if length > 1 else ts[:1]
    )
    changes: dict[str, Any] = {"timestamps": new_ts.to(demo.timestamps.dtype)}
    n = len(demo)
    idx = torch.linspace(0, n - 1, length, dtype=torch.float64).floor().long()
    for f in (
        "joint_positions",
        "joint_velocities",
        "joint_torques",
        "ee_position",
        "wrench",
        "action",
        "reward",
    ):
        v = getattr(demo, f)
        if v is not None:
            changes[f] = resample(v, length)
    if demo.ee_quaternion is not None:
        changes["ee_quaternion"] = resample_quaternions(demo.ee_quaternion, length)
    if demo.phase is not None:
        changes["phase"] = demo.phase[idx]
        changes["phase_names"] = demo.phase_names
    if demo.done is not None:
        done = torch.zeros(length, dtype=torch.bool)
        done[-1] = bool(demo.done[-1])
        changes["done"] = done
    changes["extras"] = {
        k: resample(v, length) if v.is_floating_point() else v[idx] for k, v in demo.extras.items()
    }
    return demo.replace(**changes)


def project_points(points: Tensor, pose: Pose) -> Tensor:
    """World positions expressed in ``pose``'s frame: ``p' = R^T (p - t)``; ``(..., 3) -> (..., 3)``."""
    return pose.to_local(points)


def demonstration_in_frame(demo: Demonstration, frame: str | Pose) -> Demonstration:
    """``demo`` with its Cartesian quantities expressed in a task frame.

    ``ee_position -> R^T (p - t)``, ``ee_quaternion -> q_f^* q`` (still unit and hemisphere-consistent),
    wrench force and torque ``-> R^T f``, ``R^T tau`` (about the same point, now in frame axes). The
    task frames themselves (initial / goal / switch poses) are expressed in the frame too. Joint
    quantities and actions are unchanged.

    :param frame: a :class:`Pose` or the name of one of the demo's frames (``"goal_pose"``, ...).
    """
    pose = _pose(demo, frame)
    r = pose.rotation_matrix()
    qf_inv = quat_conj(pose.quaternion)
    changes: dict[str, Any] = {}
    if demo.ee_position is not None:
        changes["ee_position"] = pose.to_local(demo.ee_position)
    if demo.ee_quaternion is not None:
        changes["ee_quaternion"] = quat_mul(qf_inv.to(demo.ee_quaternion.dtype), demo.ee_quaternion)
    if demo.wrench is not None:
        rw = r.to(demo.wrench.dtype)
        changes["wrench"] = torch.cat([demo.wrench[:, :3] @ rw, demo.wrench[:, 3:] @ rw], dim=-1)
    for f in FRAME_FIELDS:
        p = getattr(demo, f)
        if p is not None:
            changes[f] = Pose(
                pose.to_local(p.position), quat_mul(qf_inv.to(p.quaternion.dtype), p.quaternion)
            )
    return demo.replace(**changes)


def _pose(demo: Demonstration, frame: str | Pose) -> Pose:
    if isinstance(frame, Pose):
        return frame
    if frame not in FRAME_FIELDS:
        raise ValueError(f"unknown frame {frame!r}; expected one of {FRAME_FIELDS} or a Pose")
    pose = getattr(demo, frame)
    if pose is None:
        raise ValueError(f"the demonstration has no {frame}")
    return pose


@dataclass(frozen=True)
class AlignedBatch:
    """Episodes resampled to one length and stacked.

    :param values: ``(B, L, D)`` the chosen fields side by side (the time column first if requested).
    :param time: ``(L,)`` the time of each step (normalised to ``[0, 1]`` or seconds).
    :param columns: field name -> slice of the last axis of ``values`` (``"time"`` included).
    :param lengths: ``(B,)`` the original episode lengths.
    """

    values: Tensor
    time: Tensor
    columns: dict[str, slice]
    lengths: Tensor

    def field(self, name: str) -> Tensor:
        """``(B, L, d)`` the columns of one field."""
        return self.values[..., self.columns[name]]


def aligned_batch(
    ds: DemonstrationSet | Sequence[Demonstration],
    fields: Sequence[str] = ("ee_position",),
    *,
    length: int | None = None,
    time: Literal["normalized", "seconds"] | None = "normalized",
    frame: str | None = None,
    dtype: torch.dtype | None = None,
) -> AlignedBatch:
    """Stack fields of every episode into ``(B, L, D)`` after resampling to a common length.

    :param fields: per-step field names (``"ee_position"``, ``"ee_quaternion"``, ``"wrench"``, ...,
        ``"extras.<key>"``); scalar fields (reward, phase, done) become one column (as floats).
    :param length: ``L``; default the longest episode.
    :param time: prepend a time column: ``"normalized"`` (``s = t / (L - 1)`` in ``[0, 1]``), ``"seconds"``
        (``linspace(0, mean duration, L)``) or ``None`` for none.
    :param frame: express Cartesian fields in this task frame of each episode first
        (:func:`demonstration_in_frame`).
    :param dtype: output float dtype (default: that of the first field).
    :raises ValueError: for an empty set or a field the episodes lack.
    """
    demos = list(ds)
    if not demos:
        raise ValueError("aligned_batch: no episodes")
    if length is None:
        length = max(len(d) for d in demos)
    if frame is not None:
        demos = [demonstration_in_frame(d, frame) for d in demos]
    demos = [resample_demonstration(d, length) if len(d) != length else d for d in demos]
    per_field: list[Tensor] = []
    for f in fields:
        parts = []
        for i, d in enumerate(demos):
            v = d.extras.get(f.removeprefix("extras.")) if f.startswith("extras.") else getattr(d, f, None)
            if v is None:
                raise ValueError(f"aligned_batch: episode {i} has no field {f!r}")
            parts.append(v.reshape(length, -1))
        per_field.append(torch.stack(parts))
    out_dtype = dtype or next(
        (p.dtype for p in per_field if p.is_floating_point()), torch.get_default_dtype()
    )
    if time in ("normalized", None):  # None: no time column, the grid still is the phase
        t = torch.linspace(0, 1, length, dtype=out_dtype)
    elif time == "seconds":
        dur = sum(d.duration for d in demos) / len(demos)
        t = torch.linspace(0, dur, length, dtype=out_dtype)
    else:
        raise ValueError(f"aligned_batch: time must be 'normalized', 'seconds' or None, got {time!r}")
    columns: dict[str, slice] = {}
    blocks: list[Tensor] = []
    start = 0
    if time is not None:
        blocks.append(t.expand(len(demos), length).unsqueeze(-1))
        columns["time"] = slice(0, 1)
        start = 1
    for f, block in zip(fields, per_field, strict=True):
        blocks.append(block.to(out_dtype))
        columns[f] = slice(start, start + block.shape[-1])
        start += block.shape[-1]
    lengths = torch.tensor([len(d) for d in ds], dtype=torch.long)
    return AlignedBatch(torch.cat(blocks, dim=-1), t, columns, lengths)


def split_phases(ds: DemonstrationSet) -> dict[str, DemonstrationSet]:
    """One :class:`DemonstrationSet` per phase name, holding each episode's contiguous runs of that phase.

    An episode whose phase returns (A, B, A) contributes two segments to A. Segments keep their original
    timestamps, frames, success and task; empty phases give empty sets.

    :raises ValueError: if the set has no phase labels.
    """
    if len(ds) == 0:
        return {}
    names = ds[0].phase_names
    if ds[0].phase is None or names is None:
        raise ValueError("split_phases: the demonstrations have no phase labels")
    out: dict[str, list[Demonstration]] = {n: [] for n in names}
    for d in ds:
        assert d.phase is not None
        change = torch.nonzero(d.phase[1:] != d.phase[:-1]).flatten() + 1
        bounds = [0, *change.tolist(), len(d)]
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            out[names[int(d.phase[a])]].append(d.slice(a, b))
    return {n: DemonstrationSet(v, fps=ds.fps, robot_type=ds.robot_type) for n, v in out.items()}


def task_frame_params(
    ds: DemonstrationSet | Sequence[Demonstration],
    frames: Sequence[str] = ("initial_pose", "goal_pose"),
    *,
    with_time: bool = True,
    dtype: torch.dtype | None = None,
) -> tuple[Tensor, Tensor]:
    """TP-GMM task parameters of every episode: ``A`` and ``b`` with ``xi_world = A xi_local + b``.

    For ``with_time`` the data vector is ``[t, x, y, z]`` and ``A = blockdiag(1, R)``, ``b = [0, p]``;
    otherwise ``A = R``, ``b = p``. Projecting into frame ``j`` is ``A_j^{-1} (xi - b_j)`` =
    ``[t, R^T (p - b)]``.

    :return: ``A`` of shape ``(B, F, D, D)`` and ``b`` of shape ``(B, F, D)`` with ``D = 4`` (or 3).
    """
    poses = [[_pose(d, f) for f in frames] for d in ds]
    p = torch.stack([torch.stack([pose.position for pose in row]) for row in poses])  # (B, F, 3)
    q = torch.stack([torch.stack([pose.quaternion for pose in row]) for row in poses])  # (B, F, 4)
    a_all, b_all = frames_from_poses(p, q, input="time" if with_time else None)
    if dtype is not None:
        a_all, b_all = a_all.to(dtype), b_all.to(dtype)
    return a_all, b_all
