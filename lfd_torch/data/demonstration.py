"""The demonstration containers: :class:`Pose`, :class:`Demonstration` (one episode) and
:class:`DemonstrationSet` (episodes recorded at one rate by one robot).

Everything is held as :class:`torch.Tensor`; ``T`` is the number of steps of an episode. Construction
validates every field (shape, dtype, finiteness, unit quaternions) and raises :class:`ValueError` or
:class:`TypeError` naming the field, the expected shape and what was given. Nothing here imports lerobot.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

import numpy as np
import torch
from torch import Tensor

from lfd_torch.geometry.quaternion import quat_make_continuous, quat_to_matrix

if TYPE_CHECKING:
    from omegaconf import DictConfig

__all__ = [
    "FRAME_FIELDS",
    "STEP_FIELDS",
    "Demonstration",
    "DemonstrationSet",
    "Pose",
    "align_quaternion_signs",
]

#: Per-step float fields and their trailing shape; ``None`` means "any width, the same across a set".
_FLOAT_STEP_FIELDS: dict[str, tuple[int, ...] | None] = {
    "joint_positions": None,
    "joint_velocities": None,
    "joint_torques": None,
    "ee_position": (3,),
    "ee_quaternion": (4,),
    "wrench": (6,),
    "action": None,
    "reward": (),
}
#: Every optional per-step field of a :class:`Demonstration`, in export order.
STEP_FIELDS: tuple[str, ...] = (*_FLOAT_STEP_FIELDS, "done", "phase")
#: The task-frame fields of a :class:`Demonstration` (each a :class:`Pose` or ``None``).
FRAME_FIELDS: tuple[str, ...] = ("initial_pose", "goal_pose", "switch_pose")

_UNIT_TOL = 1e-3


def _shape_str(trailing: tuple[int, ...] | None, width_name: str = "D") -> str:
    if trailing is None:
        return f"(T, {width_name})"
    return "(" + ", ".join(["T", *map(str, trailing)]) + ")"


def _to_tensor(owner: str, name: str, value: Any) -> Tensor:
    if isinstance(value, Tensor):
        return value
    try:
        if isinstance(value, np.ndarray | np.generic):
            return torch.as_tensor(np.asarray(value))
        return torch.as_tensor(value)  # Python lists / scalars: floats become the default dtype
    except Exception as exc:  # noqa: BLE001 - re-raised with the field name
        raise TypeError(f"{owner}.{name}: cannot convert {type(value).__name__} to a tensor ({exc})") from exc


def _as_float(owner: str, name: str, value: Any) -> Tensor:
    t = _to_tensor(owner, name, value)
    if t.dtype == torch.bool or t.is_complex():
        raise TypeError(f"{owner}.{name}: expected a real floating tensor, got dtype {t.dtype}")
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    return t


def _check_finite(owner: str, name: str, t: Tensor) -> None:
    if t.is_floating_point():
        bad = ~torch.isfinite(t)
        if bool(bad.any()):
            idx = tuple(int(i) for i in bad.nonzero()[0])
            kind = "NaN" if bool(torch.isnan(t).any()) else "non-finite"
            raise ValueError(f"{owner}.{name}: contains {kind} values (first at index {idx})")


def align_quaternion_signs(q: Tensor) -> Tensor:
    """Make a quaternion sequence hemisphere-consistent (``<q[t-1], q[t]> >= 0``) by sign flips only.

    :param q: ``(T, 4)`` unit quaternions ``(w, x, y, z)``.
    :return: ``(T, 4)``, the same rotations, ``q[0]`` kept.
    """
    return quat_make_continuous(q)


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid pose: a position and a unit quaternion ``(w, x, y, z)``, both in the world frame.

    :param position: ``(3,)`` translation ``t``.
    :param quaternion: ``(4,)`` unit quaternion ``q`` (norm within 1e-3 of 1, stored as given).

    The pose maps local coordinates to world ones, ``p_world = R(q) p_local + t``.
    """

    position: Tensor
    quaternion: Tensor

    def __post_init__(self) -> None:
        p = _as_float("Pose", "position", self.position)
        q = _as_float("Pose", "quaternion", self.quaternion)
        if tuple(p.shape) != (3,):
            raise ValueError(f"Pose.position: expected shape (3,), got {tuple(p.shape)}")
        if tuple(q.shape) != (4,):
            raise ValueError(f"Pose.quaternion: expected shape (4,) as (w, x, y, z), got {tuple(q.shape)}")
        _check_finite("Pose", "position", p)
        _check_finite("Pose", "quaternion", q)
        norm = float(q.double().norm())
        if abs(norm - 1.0) > _UNIT_TOL:
            raise ValueError(f"Pose.quaternion: expected a unit quaternion, got norm {norm:.6g}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "quaternion", q)

    @classmethod
    def from_vector(cls, v: Tensor) -> Pose:
        """Build from a ``(7,)`` vector ``[x, y, z, qw, qx, qy, qz]`` (the layout used on disk)."""
        v = _as_float("Pose", "vector", v)
        if tuple(v.shape) != (7,):
            raise ValueError(
                f"Pose.vector: expected shape (7,) = [x, y, z, qw, qx, qy, qz], got {tuple(v.shape)}"
            )
        return cls(v[:3].clone(), v[3:].clone())

    def to_vector(self) -> Tensor:
        """``(7,)`` vector ``[x, y, z, qw, qx, qy, qz]``."""
        return torch.cat([self.position, self.quaternion.to(self.position.dtype)])

    def rotation_matrix(self) -> Tensor:
        """``(3, 3)`` rotation matrix ``R(q)``."""
        return quat_to_matrix(self.quaternion, validate=False)

    def to_local(self, points: Tensor) -> Tensor:
        """Express world points in this frame: ``p' = R^T (p - t)``.

        :param points: ``(..., 3)`` world positions.
        :return: ``(..., 3)`` positions in the pose's frame.
        """
        r = self.rotation_matrix().to(points.dtype)
        return (points - self.position.to(points.dtype)) @ r

    def to_world(self, points: Tensor) -> Tensor:
        """Inverse of :meth:`to_local`: ``p = R p' + t`` for ``(..., 3)`` points."""
        r = self.rotation_matrix().to(points.dtype)
        return points @ r.T + self.position.to(points.dtype)

    def equals(self, other: Pose) -> bool:
        """Exact (bitwise value) equality of position and quaternion."""
        return torch.equal(self.position, other.position) and torch.equal(self.quaternion, other.quaternion)

    def __repr__(self) -> str:
        p = ", ".join(f"{x:.4g}" for x in self.position.tolist())
        q = ", ".join(f"{x:.4g}" for x in self.quaternion.tolist())
        return f"Pose(position=[{p}], quaternion=[{q}])"


def _as_success(value: Any) -> bool:
    """``success`` as a Python bool: a bool, or one bool / 0-1 integer element of a tensor or array."""
    own = "Demonstration.success"
    if isinstance(value, bool):
        return value
    if isinstance(value, Tensor | np.ndarray | np.generic):
        a = value.detach().cpu().numpy() if isinstance(value, Tensor) else np.asarray(value)
        if a.size != 1:
            raise ValueError(f"{own}: expected one bool, got shape {tuple(a.shape)}")
        if a.dtype == np.bool_:
            return bool(a.reshape(()))
        if a.dtype.kind in "iu" and int(a.reshape(())) in (0, 1):
            return bool(a.reshape(()))
        raise TypeError(
            f"{own}: expected bool (or a 0/1 integer element), got {a.dtype} value {a.reshape(())!r}"
        )
    raise TypeError(f"{own}: expected bool or None, got {type(value).__name__}")


def _as_pose(name: str, value: Any) -> Pose | None:
    """Validate a task-frame field; a :class:`Pose` is checked again (its tensors may have been edited)."""
    if value is None:
        return None
    parts = None
    if isinstance(value, Pose):
        parts = (value.position, value.quaternion)
    elif isinstance(value, tuple | list) and len(value) == 2:
        parts = (value[0], value[1])
    if parts is not None:
        try:
            checked = Pose(*parts)
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"Demonstration.{name}: {exc}") from exc
        same = isinstance(value, Pose) and checked.position is value.position
        return value if same and checked.quaternion is value.quaternion else checked
    t = _as_float("Demonstration", name, value)
    if tuple(t.shape) == (7,):
        try:
            return Pose.from_vector(t)
        except ValueError as exc:
            raise ValueError(f"Demonstration.{name}: {exc}") from exc
    raise TypeError(
        f"Demonstration.{name}: expected a Pose, a (position, quaternion) pair or a (7,) vector "
        f"[x, y, z, qw, qx, qy, qz], got {type(value).__name__} of shape {tuple(t.shape)}"
    )


@dataclass(kw_only=True, eq=False)
class Demonstration:
    """One demonstration episode. Every field but ``timestamps`` is optional (``None`` when absent).

    Construct with keyword arguments; tensors, numpy arrays and nested lists are accepted and converted
    (floating dtypes are kept — float32 goes to disk losslessly — integer input becomes the default float
    dtype). ``T`` is ``len(timestamps)``.

    :param timestamps: ``(T,)`` seconds, strictly increasing (LeRobot's ``timestamp``; exported datasets
        must also step by ``1 / fps``).
    :param joint_positions: ``(T, J)`` joint angles [rad] (``J = 7`` for a Panda).
    :param joint_velocities: ``(T, J)`` joint velocities [rad/s].
    :param joint_torques: ``(T, J)`` measured / commanded joint torques [N m].
    :param ee_position: ``(T, 3)`` end-effector (tool centre point) position in the world frame [m].
    :param ee_quaternion: ``(T, 4)`` end-effector orientation ``(w, x, y, z)`` in the world frame: unit
        (norm within 1e-3) and hemisphere-consistent (``<q[t-1], q[t]> >= 0``; use
        :func:`align_quaternion_signs` to make it so).
    :param wrench: ``(T, 6)`` contact wrench ``[fx, fy, fz, tx, ty, tz]`` [N, N m] that the environment
        exerts on the end effector (the held part included), expressed in the world frame about the
        tool centre point, with the held part's weight (gravity) removed. Free motion reads zero; pushing
        a peg down (-z) onto a surface reads ``fz > 0``.
    :param action: ``(T, A)`` the command the task used at each step (e.g. a desired pose or torques).
    :param reward: ``(T,)`` reward received after the step (LeRobot ``next.reward``).
    :param done: ``(T,)`` bool, episode terminated after the step (LeRobot ``next.done``).
    :param phase: ``(T,)`` int64 phase label per step, indexing ``phase_names``.
    :param phase_names: names of the phases (e.g. ``("approaching", "assembling")``); defaults to
        ``("phase_0", ...)`` when ``phase`` is given without names.
    :param initial_pose: task frame at the episode's start (measured EE pose).
    :param goal_pose: task frame of the goal (e.g. the hole).
    :param switch_pose: EE pose *measured* where the phase switched (not a scripted target).
    :param success: whether the episode succeeded.
    :param task: natural-language task string (LeRobot's ``task``).
    :param extras: other per-step features ``name -> (T, ...)`` tensor (e.g. from an imported dataset);
        exported under their own name.

    Validation runs at construction and again, on the values as written, at every export
    (:meth:`DemonstrationSet.to_lerobot`): a field edited in place or reassigned after construction is
    caught there (:meth:`validate` runs the same checks on demand). Prefer deriving changed copies with
    :meth:`replace` (which validates at once).
    """

    timestamps: Tensor
    joint_positions: Tensor | None = None
    joint_velocities: Tensor | None = None
    joint_torques: Tensor | None = None
    ee_position: Tensor | None = None
    ee_quaternion: Tensor | None = None
    wrench: Tensor | None = None
    action: Tensor | None = None
    reward: Tensor | None = None
    done: Tensor | None = None
    phase: Tensor | None = None
    phase_names: tuple[str, ...] | None = None
    initial_pose: Pose | None = None
    goal_pose: Pose | None = None
    switch_pose: Pose | None = None
    success: bool | None = None
    task: str = ""
    extras: dict[str, Tensor] = field(default_factory=dict)

    def __post_init__(self) -> None:
        own = "Demonstration"
        ts = _as_float(own, "timestamps", self.timestamps)
        if ts.ndim != 1 or ts.shape[0] < 1:
            raise ValueError(f"{own}.timestamps: expected shape (T,) with T >= 1, got {tuple(ts.shape)}")
        _check_finite(own, "timestamps", ts)
        if ts.shape[0] > 1:
            steps = ts[1:] - ts[:-1]
            if bool((steps <= 0).any()):
                i = int((steps <= 0).nonzero()[0])
                raise ValueError(
                    f"{own}.timestamps: must be strictly increasing; timestamps[{i}] = {float(ts[i])!r} "
                    f">= timestamps[{i + 1}] = {float(ts[i + 1])!r}"
                )
        self.timestamps = ts
        n = ts.shape[0]

        widths: dict[str, int] = {}
        for name, trailing in _FLOAT_STEP_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            t = _as_float(own, name, value)
            if trailing is None:
                ok = t.ndim == 2 and t.shape[0] == n and t.shape[1] >= 1
            else:
                ok = tuple(t.shape) == (n, *trailing)
            if not ok:
                width = "J" if name.startswith("joint_") else "A"
                raise ValueError(
                    f"{own}.{name}: expected shape {_shape_str(trailing, width)} with T = {n} "
                    f"(from timestamps), got {tuple(t.shape)}"
                )
            _check_finite(own, name, t)
            if name.startswith("joint_"):
                widths[name] = t.shape[1]
            setattr(self, name, t)
        if len(set(widths.values())) > 1:
            raise ValueError(f"{own}: joint fields must share the joint count J, got {widths}")

        if self.ee_quaternion is not None:
            q = self.ee_quaternion
            norms = q.double().norm(dim=-1)
            bad = (norms - 1).abs() > _UNIT_TOL
            if bool(bad.any()):
                i = int(bad.nonzero()[0])
                raise ValueError(
                    f"{own}.ee_quaternion: expected unit quaternions (w, x, y, z); step {i} has norm "
                    f"{float(norms[i]):.6g}"
                )
            if n > 1:
                dots = (q[1:] * q[:-1]).sum(-1)
                if bool((dots < 0).any()):
                    i = int((dots < 0).nonzero()[0]) + 1
                    raise ValueError(
                        f"{own}.ee_quaternion: not hemisphere-consistent, <q[{i - 1}], q[{i}]> < 0; "
                        "pass align_quaternion_signs(q) (sign flips only, same rotations)"
                    )

        if self.done is not None:
            d = _to_tensor(own, "done", self.done)
            if tuple(d.shape) != (n,):
                raise ValueError(f"{own}.done: expected shape (T,) with T = {n}, got {tuple(d.shape)}")
            if d.dtype != torch.bool:
                if d.is_floating_point() or not bool(((d == 0) | (d == 1)).all()):
                    raise TypeError(f"{own}.done: expected a bool tensor (or 0/1 integers), got {d.dtype}")
                d = d.bool()
            self.done = d

        if self.phase is not None:
            p = _to_tensor(own, "phase", self.phase)
            if p.is_floating_point() or p.dtype == torch.bool or p.is_complex():
                raise TypeError(f"{own}.phase: expected integer phase labels, got dtype {p.dtype}")
            if tuple(p.shape) != (n,):
                raise ValueError(f"{own}.phase: expected shape (T,) with T = {n}, got {tuple(p.shape)}")
            p = p.long()
            if bool((p < 0).any()):
                raise ValueError(f"{own}.phase: labels must be >= 0, got min {int(p.min())}")
            if self.phase_names is None:
                self.phase_names = tuple(f"phase_{k}" for k in range(int(p.max()) + 1))
            self.phase = p
        if self.phase_names is not None:
            names = tuple(self.phase_names)
            if not all(isinstance(s, str) for s in names) or len(set(names)) != len(names):
                raise ValueError(f"{own}.phase_names: expected distinct strings, got {names!r}")
            if self.phase is None:
                raise ValueError(f"{own}.phase_names: given without phase labels")
            if int(self.phase.max()) >= len(names):
                raise ValueError(
                    f"{own}.phase: label {int(self.phase.max())} out of range for phase_names {names!r}"
                )
            self.phase_names = names

        for name in FRAME_FIELDS:
            setattr(self, name, _as_pose(name, getattr(self, name)))

        if self.success is not None:
            self.success = _as_success(self.success)

        if not isinstance(self.task, str):
            raise TypeError(f"{own}.task: expected a str, got {type(self.task).__name__}")

        extras: dict[str, Tensor] = {}
        for key, value in dict(self.extras).items():
            name = f"extras[{key!r}]"
            if not isinstance(key, str) or not key:
                raise TypeError(f"{own}.extras: keys must be non-empty strings, got {key!r}")
            t = _to_tensor(own, name, value)
            if t.is_complex():
                raise TypeError(
                    f"{own}.{name}: expected a real (float, integer or bool) tensor, got {t.dtype}"
                )
            if t.ndim < 1 or t.shape[0] != n:
                raise ValueError(f"{own}.{name}: expected shape (T, ...) with T = {n}, got {tuple(t.shape)}")
            _check_finite(own, name, t)
            extras[key] = t
        self.extras = extras

    # ------------------------------------------------------------------ accessors
    def __len__(self) -> int:
        """Number of steps ``T``."""
        return int(self.timestamps.shape[0])

    @property
    def num_steps(self) -> int:
        """Number of steps ``T``."""
        return len(self)

    @property
    def duration(self) -> float:
        """``timestamps[-1] - timestamps[0]`` in seconds."""
        return float(self.timestamps[-1] - self.timestamps[0])

    def present_fields(self) -> tuple[str, ...]:
        """Names of the per-step fields (of :data:`STEP_FIELDS`) that are not ``None``."""
        return tuple(f for f in STEP_FIELDS if getattr(self, f) is not None)

    def frames(self) -> dict[str, Pose]:
        """The task frames that are present, ``{"initial_pose": Pose, ...}``."""
        return {f: getattr(self, f) for f in FRAME_FIELDS if getattr(self, f) is not None}

    def replace(self, **changes: Any) -> Demonstration:
        """A validated copy with some fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def validate(self) -> Demonstration:
        """Run the construction checks again on the current field values (they may have been edited in
        place or reassigned since construction).

        :return: a validated copy (converted as at construction; tensors are shared, not copied). The
            instance itself is not changed.
        :raises ValueError: or :class:`TypeError`, naming the field, as the constructor does.
        """
        return dataclasses.replace(self)

    def slice(self, start: int, stop: int) -> Demonstration:
        """Steps ``start:stop`` as a new demonstration (timestamps kept, frames/task/success copied)."""
        n = len(self)
        lo, hi, _ = slice(start, stop).indices(n)
        if hi <= lo:
            raise ValueError(f"Demonstration.slice: empty range {start}:{stop} of an episode with T = {n}")
        changes: dict[str, Any] = {"timestamps": self.timestamps[lo:hi]}
        for f in STEP_FIELDS:
            v = getattr(self, f)
            if v is not None:
                changes[f] = v[lo:hi]
        if self.phase is not None:
            changes["phase_names"] = self.phase_names
        changes["extras"] = {k: v[lo:hi] for k, v in self.extras.items()}
        return self.replace(**changes)

    def to(self, dtype: torch.dtype | None = None, device: torch.device | str | None = None) -> Demonstration:
        """Copy with float tensors cast to ``dtype`` and all tensors moved to ``device``."""

        def cast(t: Tensor) -> Tensor:
            new_dtype = dtype if t.is_floating_point() and dtype is not None else t.dtype
            return t.to(device=device, dtype=new_dtype)

        changes: dict[str, Any] = {"timestamps": cast(self.timestamps)}
        for f in STEP_FIELDS:
            v = getattr(self, f)
            if v is not None:
                changes[f] = cast(v)
        for f in FRAME_FIELDS:
            p = getattr(self, f)
            if p is not None:
                changes[f] = Pose(cast(p.position), cast(p.quaternion))
        changes["extras"] = {k: cast(v) for k, v in self.extras.items()}
        return self.replace(**changes)

    def equals(self, other: Demonstration) -> bool:
        """Exact equality of every field (tensor values and dtypes, frames, success, task, extras)."""

        def same(a: Tensor | None, b: Tensor | None) -> bool:
            if a is None or b is None:
                return a is None and b is None
            return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)

        if not same(self.timestamps, other.timestamps):
            return False
        if any(not same(getattr(self, f), getattr(other, f)) for f in STEP_FIELDS):
            return False
        for f in FRAME_FIELDS:
            a, b = getattr(self, f), getattr(other, f)
            if (a is None) != (b is None) or (a is not None and not a.equals(b)):
                return False
        if self.extras.keys() != other.extras.keys():
            return False
        return (
            all(same(v, other.extras[k]) for k, v in self.extras.items())
            and self.phase_names == other.phase_names
            and self.success == other.success
            and self.task == other.task
        )

    def __repr__(self) -> str:
        parts = [f"T={len(self)}"]
        for f in self.present_fields():
            parts.append(f"{f}={tuple(getattr(self, f).shape)}")
        if self.frames():
            parts.append("frames=" + "/".join(k.removesuffix("_pose") for k in self.frames()))
        if self.success is not None:
            parts.append(f"success={self.success}")
        if self.extras:
            parts.append(f"extras={sorted(self.extras)}")
        parts.append(f"task={self.task!r}")
        return "Demonstration(" + ", ".join(parts) + ")"


class DemonstrationSet(Sequence[Demonstration]):
    """Episodes recorded at one rate by one robot; a read-only sequence of :class:`Demonstration`.

    :param demos: the episodes. They must carry the same fields (a field is present in all or none), the
        same widths (``J``, ``A``, extras' trailing shapes) and the same ``phase_names``.
    :param fps: recording rate in frames per second (LeRobot's ``fps``).
    :param robot_type: robot name, e.g. ``"panda"`` (LeRobot's ``robot_type``).
    :raises ValueError: naming the episode and field that disagree with episode 0.
    """

    def __init__(self, demos: Iterable[Demonstration], fps: float, robot_type: str | None = None) -> None:
        self._demos: list[Demonstration] = list(demos)
        if isinstance(fps, bool) or not isinstance(fps, int | float) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"DemonstrationSet.fps: expected a positive number, got {fps!r}")
        self.fps: float = int(fps) if float(fps).is_integer() else float(fps)
        if robot_type is not None and not isinstance(robot_type, str):
            raise TypeError(
                f"DemonstrationSet.robot_type: expected str or None, got {type(robot_type).__name__}"
            )
        self.robot_type = robot_type
        for i, d in enumerate(self._demos):
            if not isinstance(d, Demonstration):
                raise TypeError(f"DemonstrationSet: item {i} is a {type(d).__name__}, not a Demonstration")
        if self._demos:
            ref = self._demos[0]
            for i, d in enumerate(self._demos[1:], start=1):
                _check_compatible(ref, d, i)

    # ------------------------------------------------------------------ sequence protocol
    def __len__(self) -> int:
        return len(self._demos)

    @overload
    def __getitem__(self, index: int) -> Demonstration: ...

    @overload
    def __getitem__(self, index: slice) -> DemonstrationSet: ...

    def __getitem__(self, index: int | slice) -> Demonstration | DemonstrationSet:
        if isinstance(index, slice):
            return DemonstrationSet(self._demos[index], fps=self.fps, robot_type=self.robot_type)
        return self._demos[index]

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self._demos)

    @property
    def demos(self) -> list[Demonstration]:
        """A copy of the list of episodes."""
        return list(self._demos)

    @property
    def lengths(self) -> Tensor:
        """``(B,)`` int64 number of steps of each episode."""
        return torch.tensor([len(d) for d in self._demos], dtype=torch.long)

    @property
    def num_frames(self) -> int:
        """Total number of steps over all episodes."""
        return sum(len(d) for d in self._demos)

    def present_fields(self) -> tuple[str, ...]:
        """Per-step fields present in the set (empty for an empty set)."""
        return self._demos[0].present_fields() if self._demos else ()

    def stack(self, name: str) -> Tensor:
        """Concatenate one per-step field over all episodes: ``(sum T, ...)``.

        :param name: a name of :data:`STEP_FIELDS`, ``"timestamps"`` or ``"extras.<key>"``.
        """
        parts = [_get_step_field(d, name) for d in self._demos]
        return torch.cat(parts, dim=0)

    def validate(self, owner: str = "DemonstrationSet") -> DemonstrationSet:
        """Run every check of construction again — each episode's (:meth:`Demonstration.validate`), the
        set's ``fps`` / ``robot_type`` and the agreement of the episodes — on the current values.

        :param owner: prefix of the error messages (the exporter passes ``"to_lerobot"``).
        :return: a validated copy (tensors shared); the set itself is not changed.
        :raises ValueError: or :class:`TypeError`, ``"<owner>: episode <i>: <field>: <problem>"``.
        """
        demos = []
        for i, d in enumerate(self._demos):
            if not isinstance(d, Demonstration):
                raise TypeError(f"{owner}: item {i} is a {type(d).__name__}, not a Demonstration")
            try:
                demos.append(d.validate())
            except (ValueError, TypeError) as exc:
                raise type(exc)(f"{owner}: episode {i}: {exc}") from exc
        try:
            return DemonstrationSet(demos, fps=self.fps, robot_type=self.robot_type)
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"{owner}: {exc}") from exc

    def check_timing(self, tolerance_s: float = 1e-4) -> None:
        """Raise ``ValueError`` unless every episode's timestamps step by ``1 / fps`` (within tolerance),
        which LeRobot requires when it loads a dataset."""
        period = 1.0 / self.fps
        for i, d in enumerate(self._demos):
            if len(d) < 2:
                continue
            dt = (d.timestamps[1:] - d.timestamps[:-1]).double()
            err = (dt - period).abs()
            if bool((err > tolerance_s).any()):
                k = int(err.argmax())
                raise ValueError(
                    f"DemonstrationSet: episode {i} timestamps step by {float(dt[k]):.6g} s at step {k}, "
                    f"expected 1/fps = {period:.6g} s (tolerance {tolerance_s} s)"
                )

    def equals(self, other: DemonstrationSet) -> bool:
        """Exact equality of fps, robot type and every episode (see :meth:`Demonstration.equals`)."""
        return (
            self.fps == other.fps
            and self.robot_type == other.robot_type
            and len(self) == len(other)
            and all(a.equals(b) for a, b in zip(self, other, strict=True))
        )

    def __repr__(self) -> str:
        lens = self.lengths
        span = f"T={int(lens.min())}..{int(lens.max())}" if len(self) else "empty"
        return (
            f"DemonstrationSet({len(self)} episodes, {span}, fps={self.fps}, robot_type={self.robot_type!r}, "
            f"fields={list(self.present_fields())})"
        )

    # ------------------------------------------------------------------ LeRobot I/O
    def to_lerobot(
        self,
        root: str | Path,
        repo_id: str = "local/lfd_torch",
        *,
        overwrite: bool = False,
        tolerance_s: float | None = 1e-4,
        progress: bool = False,
    ) -> Path:
        """Export as a LeRobot v3.0 dataset written by lerobot itself (atomic; lossless for float32).

        :param root: destination directory (must not exist unless ``overwrite``).
        :param repo_id: the id to open it with, ``LeRobotDataset(repo_id, root=root)``.
        :param overwrite: atomically replace an existing dataset at ``root``.
        :param tolerance_s: require timestamps to step by ``1 / fps`` within this (``None``: no check).
        :param progress: tqdm bar over episodes.
        :return: the dataset directory. See :func:`lfd_torch.data.lerobot_export.export_lerobot`.
        """
        from lfd_torch.data.lerobot_export import export_lerobot

        return export_lerobot(
            self, root, repo_id=repo_id, overwrite=overwrite, tolerance_s=tolerance_s, progress=progress
        )

    @classmethod
    def from_lerobot(
        cls,
        root: str | Path,
        features: Mapping[str, str | None] | DictConfig | None = None,
        *,
        episodes: Sequence[int] | None = None,
        derive_frames: bool | None = None,
        align_quaternions: bool = True,
    ) -> DemonstrationSet:
        """Import any LeRobot v3.0 dataset directory (tabular features), offline, by bulk pyarrow reads.

        :param features: dataset key -> field mapping (dict or omegaconf ``DictConfig``), e.g.
            ``{"observation.state": "joint_positions"}``; ``None`` for the default mapping.
        :param episodes: episode indices to load (default all).
        :param derive_frames: derive absent task frames from first / last poses (``None``: only for
            datasets not written by lfd_torch).
        :param align_quaternions: sign-align EE quaternions that flip hemisphere.
        See :func:`lfd_torch.data.lerobot_import.import_lerobot` for the mapping syntax and the errors.
        """
        from lfd_torch.data.lerobot_import import import_lerobot

        return import_lerobot(
            root,
            features=features,
            episodes=episodes,
            derive_frames=derive_frames,
            align_quaternions=align_quaternions,
        )


def _get_step_field(d: Demonstration, name: str) -> Tensor:
    if name == "timestamps":
        return d.timestamps
    if name.startswith("extras."):
        key = name.removeprefix("extras.")
        if key not in d.extras:
            raise KeyError(f"extras key {key!r} not present (have {sorted(d.extras)})")
        return d.extras[key]
    if name not in STEP_FIELDS:
        known = ("timestamps", *STEP_FIELDS)
        raise KeyError(f"unknown field {name!r}; expected one of {known} or 'extras.<key>'")
    v = getattr(d, name)
    if v is None:
        raise KeyError(f"field {name!r} is absent (None) in this set")
    return v


def _check_compatible(ref: Demonstration, d: Demonstration, i: int) -> None:
    def fail(what: str) -> None:
        raise ValueError(f"DemonstrationSet: episode {i} {what} (every episode must match episode 0)")

    for f in STEP_FIELDS:
        a, b = getattr(ref, f), getattr(d, f)
        if (a is None) != (b is None):
            fail(f"lacks {f} where episode 0 has it" if b is None else f"has {f} where episode 0 lacks it")
        if a is not None and a.shape[1:] != b.shape[1:]:
            fail(f"has {f} of shape {_shape_tail(b)} where episode 0 has {_shape_tail(a)}")
    if ref.phase_names != d.phase_names:
        fail(f"has phase_names {d.phase_names!r} where episode 0 has {ref.phase_names!r}")
    for f in FRAME_FIELDS:
        if (getattr(ref, f) is None) != (getattr(d, f) is None):
            fail(f"{'lacks' if getattr(d, f) is None else 'has'} {f} unlike episode 0")
    if (ref.success is None) != (d.success is None):
        fail("differs from episode 0 in whether success is set")
    if ref.extras.keys() != d.extras.keys():
        fail(f"has extras {sorted(d.extras)} where episode 0 has {sorted(ref.extras)}")
    for k, v in ref.extras.items():
        if v.shape[1:] != d.extras[k].shape[1:] or v.dtype != d.extras[k].dtype:
            fail(f"has extras[{k!r}] of shape {_shape_tail(d.extras[k])} {d.extras[k].dtype}")


def _shape_tail(t: Tensor) -> str:
    return "(T, " + ", ".join(map(str, t.shape[1:])) + ")" if t.ndim > 1 else "(T,)"
