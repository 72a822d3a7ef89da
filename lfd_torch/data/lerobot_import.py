"""Import any LeRobot v3.0 dataset directory into a :class:`~lfd_torch.data.DemonstrationSet`.

Reads the parquet files in bulk with pyarrow (one columnar read per file, then one split by episode),
fully offline and without importing lerobot. Only tabular features are read: video and image features
are skipped with a warning (decoding them needs a video decoder such as torchcodec or PyAV through
``LeRobotDataset``).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfd_torch.data import _arrow
from lfd_torch.data.demonstration import FRAME_FIELDS, STEP_FIELDS, Demonstration, DemonstrationSet, Pose
from lfd_torch.data.schema import (
    DEFAULT_FEATURE_MAP,
    LFD_META_PATH,
    FeatureSource,
    LeRobotFormatError,
    parse_feature_map,
)
from lfd_torch.geometry.quaternion import quat_make_continuous

__all__ = ["episode_from_columns", "group_sources", "import_lerobot", "read_lfd_meta", "resolve_feature_map"]

_SCALAR_TARGETS = {"reward", "done", "phase", "success"}


def read_lfd_meta(root: Path) -> dict[str, Any] | None:
    """Our sidecar ``meta/lfd_torch.json`` if the dataset was written by lfd_torch, else ``None``."""
    path = root / LFD_META_PATH
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise LeRobotFormatError(f"{path}: unreadable JSON ({exc})") from exc


def resolve_feature_map(
    info: dict[str, Any], features: Mapping[str, str] | Any | None, info_path: Path
) -> tuple[list[FeatureSource], list[str]]:
    """Decide which dataset features become which container fields.

    :param features: ``None`` for :data:`~lfd_torch.data.schema.DEFAULT_FEATURE_MAP` plus every other
        tabular feature as an extra, or a user mapping (see :func:`~lfd_torch.data.schema.parse_feature_map`),
        which is taken as the complete list.
    :return: the sources, and (default mapping only) the names of skipped video / image features.
    """
    declared = info["features"]
    skipped = [k for k, ft in declared.items() if ft["dtype"] in ("video", "image")]
    reserved = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
    if features is None:
        sources: list[FeatureSource] = []
        taken: set[str] = set()
        for key, target in DEFAULT_FEATURE_MAP.items():
            if key in declared and key not in skipped and target not in taken:
                sources.append(FeatureSource(key, target))
                taken.add(target)
        used = {s.key for s in sources}
        for key, ft in declared.items():
            if key not in used and key not in reserved and ft["dtype"] in _arrow.TABULAR_DTYPES:
                sources.append(FeatureSource(key, f"extras.{key}"))
            elif key not in used and key not in reserved and key not in skipped:
                skipped.append(key)
        return sources, skipped
    sources = parse_feature_map(features)  # explicit: unmapped features (videos included) are left out
    for s in sources:
        if s.key not in declared:
            raise LeRobotFormatError(
                f"{info_path}: feature {s.key!r} (mapped to {s.target!r}) is not in this dataset; "
                f"it has {sorted(declared)}"
            )
        if declared[s.key]["dtype"] not in _arrow.TABULAR_DTYPES:
            raise LeRobotFormatError(
                f"{info_path}: feature {s.key!r} has dtype {declared[s.key]['dtype']!r}; "
                "only tabular features "
                "can be imported (video / image frames need a video decoder through LeRobotDataset)"
            )
    return sources, []


def _select(
    values: np.ndarray, s: FeatureSource, info_path: Path | str, shape: tuple[int, ...]
) -> np.ndarray:
    if s.start is None and s.stop is None:
        return values
    if values.ndim != 2:
        raise LeRobotFormatError(f"{info_path}: cannot slice {s.spec!r}: feature {s.key!r} has shape {shape}")
    width = values.shape[1]
    problems = []
    for name, i in (("start", s.start), ("stop", s.stop)):
        if i is None:
            continue
        if i < -width:
            problems.append(f"{name} {i} is before its first column (width {width})")
        elif i > width or (name == "start" and i == width):
            problems.append(f"{name} {i} is past its width {width}")
    lo, hi, _ = slice(s.start, s.stop).indices(width)
    if not problems and hi <= lo:
        problems.append(f"is empty (columns {lo}:{hi} of {width})")
    if problems:  # never clipped: a slice is taken as written or refused
        raise LeRobotFormatError(
            f"{info_path}: slice {s.spec!r} of feature {s.key!r} (per-frame shape ({width},)): "
            + "; ".join(problems)
        )
    return values[:, lo:hi]


def _expected(target: str) -> tuple[int, ...] | None:
    return {"ee_position": (3,), "ee_quaternion": (4,), "wrench": (6,), "ee_pose": (7,)}.get(
        target, (7,) if target in FRAME_FIELDS else None
    )


_WIDTH_TARGETS = {"joint_positions", "joint_velocities", "joint_torques", "action"}


def _check_target_shape(values: np.ndarray, s: FeatureSource, path: Path | str) -> None:
    """Raise if a feature's per-frame shape cannot fill its field (``values`` is ``(N, ...)``)."""
    width = values.shape[1:]
    want = _expected(s.target)
    if want is not None:
        ok = width == want
    elif s.target in _SCALAR_TARGETS:
        ok, want = width == (), (1,)
    elif s.target in _WIDTH_TARGETS:
        ok, want = len(width) <= 1, ("D",)
    else:
        ok = True
    if not ok:
        raise LeRobotFormatError(
            f"{path}: feature {s.spec!r} has per-frame shape {width or (1,)} "
            f"but field {s.target!r} needs {want}"
        )


def _torch(values: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(values))


def import_lerobot(
    root: str | Path,
    features: Mapping[str, str] | Any | None = None,
    *,
    episodes: Sequence[int] | None = None,
    derive_frames: bool | None = None,
    align_quaternions: bool = True,
) -> DemonstrationSet:
    """Load a LeRobot v3.0 dataset directory into containers.

    :param root: dataset directory (holding ``meta/info.json``).
    :param features: ``None`` (default mapping, see :func:`resolve_feature_map`) or a dict / omegaconf
        ``DictConfig`` ``{"dataset.key": "field"}``, e.g. ``{"observation.state[0:7]": "joint_positions",
        "observation.state[7:14]": "joint_velocities", "action": "action"}``. Fields: the per-step fields
        of :class:`Demonstration`, ``ee_pose`` (7-vector xyz + wxyz), ``initial_pose`` / ``goal_pose`` /
        ``switch_pose`` (7-vectors, first frame's value), ``success`` (last frame's value),
        ``extras`` / ``extras.<name>``.
    :param episodes: episode indices to load (default all), in the order given.
    :param derive_frames: fill absent task frames from the episode: ``initial_pose`` = first EE pose,
        ``goal_pose`` = last EE pose, ``switch_pose`` = EE pose at the first phase change (when every
        episode has one); identity orientation when the dataset has no EE quaternion. ``None`` (default)
        derives for datasets not written by lfd_torch, so our own round trips stay exact.
    :param align_quaternions: sign-align EE quaternions that are not hemisphere-consistent (the same
        rotations; a dataset written by lfd_torch never needs it).
    :raises LeRobotFormatError: naming the file and the feature, for a missing ``meta/info.json``, a v2.x
        dataset (with the converter command), unreadable / truncated parquet, a missing feature, NaN / inf
        values, shapes that disagree with ``meta/info.json`` or with the field, or inconsistent episodes.
    """
    root = Path(root).expanduser()
    info = _arrow.read_info(root)
    info_path = root / _arrow.INFO_PATH
    lfd_meta = read_lfd_meta(root)
    sources, skipped = resolve_feature_map(info, features, info_path)
    if skipped:
        warnings.warn(
            f"{root}: skipped non-tabular features {skipped} (video / image frames are not imported; "
            "decode them with LeRobotDataset and a video decoder such as torchcodec or PyAV)",
            UserWarning,
            stacklevel=2,
        )
    if derive_frames is None:
        derive_frames = lfd_meta is None

    declared = info["features"]
    base = ["timestamp", "episode_index", "index", "task_index"]
    for k in base:
        if k not in declared:
            raise LeRobotFormatError(f"{info_path}: required feature {k!r} is not declared")
    keys = list(dict.fromkeys([*base, *(s.key for s in sources)]))

    ep_meta = _arrow.read_episodes_meta(root, optional=["data/chunk_index", "data/file_index"])
    meta_eps = ep_meta.column("episode_index").to_numpy()
    meta_from = ep_meta.column("dataset_from_index").to_numpy()
    meta_to = ep_meta.column("dataset_to_index").to_numpy()
    meta_by_ep = {int(e): (int(a), int(b)) for e, a, b in zip(meta_eps, meta_from, meta_to, strict=True)}
    paths = None
    if episodes is not None and "data/file_index" in ep_meta.column_names:  # read only the files needed
        template = info.get("data_path") or "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
        chunk = ep_meta.column("data/chunk_index").to_numpy()
        file = ep_meta.column("data/file_index").to_numpy()
        where = {int(e): (int(c), int(f)) for e, c, f in zip(meta_eps, chunk, file, strict=True)}
        needed = sorted({where[int(e)] for e in episodes if int(e) in where})
        paths = [root / template.format(chunk_index=c, file_index=f) for c, f in needed] or None

    cols, _files = _arrow.read_columns(root, info, keys, paths=paths)
    order = np.argsort(cols["index"], kind="stable")
    if not np.all(order == np.arange(len(order))):
        cols = {k: v[order] for k, v in cols.items()}
    ep_col = cols["episode_index"]
    index = cols["index"]

    wanted = list(meta_by_ep) if episodes is None else [int(e) for e in episodes]
    tasks = _arrow.read_tasks(root)
    data_path = root / (info.get("data_path") or "data")

    per_field = group_sources(sources, {k: v[:1] for k, v in cols.items()}, declared, info_path)

    phase_names = None
    if lfd_meta is not None and lfd_meta.get("phase_names"):
        phase_names = tuple(lfd_meta["phase_names"])
    elif "phase" in per_field:  # one name list for the whole set, from the largest label anywhere
        s = per_field["phase"][0]
        labels = _select(cols[s.key], s, info_path, declared[s.key]["shape"])
        if labels.dtype.kind in "iu" and len(labels):
            phase_names = tuple(f"phase_{k}" for k in range(int(labels.max()) + 1))

    demos: list[Demonstration] = []
    for e in wanted:
        if e not in meta_by_ep:
            raise LeRobotFormatError(f"{root / _arrow.EPISODES_DIR}: episode {e} not in the episode metadata")
        start, stop = meta_by_ep[e]
        lo, hi = (int(i) for i in np.searchsorted(index, [start, stop]))
        if hi - lo != stop - start or hi <= lo or not (ep_col[lo] == e and ep_col[hi - 1] == e):
            raise LeRobotFormatError(
                f"{data_path}: episode {e}: meta/episodes says rows [{start}, {stop}) "
                f"but the data files disagree (truncated or inconsistent dataset)"
            )
        if hi < len(ep_col) and ep_col[hi] == e or lo > 0 and ep_col[lo - 1] == e:
            raise LeRobotFormatError(f"{data_path}: episode {e} has more frames than meta/episodes records")
        demos.append(_build_episode(e, cols, lo, hi, per_field, tasks, phase_names, align_quaternions, root))

    if derive_frames and demos:
        demos = _derive_frames(demos)
    return DemonstrationSet(demos, fps=info["fps"], robot_type=info.get("robot_type"))


def group_sources(
    sources: list[FeatureSource],
    sample: Mapping[str, np.ndarray],
    declared: Mapping[str, Any],
    where: Path | str,
) -> dict[str, list[FeatureSource]]:
    """Group the sources by target field, checking that each feature's per-frame shape (seen on
    ``sample``, ``key -> (N, ...)`` rows) can fill its field.

    :raises LeRobotFormatError: naming ``where`` and the feature.
    """
    per_field: dict[str, list[FeatureSource]] = {}
    for s in sources:
        per_field.setdefault(s.target, []).append(s)
        _check_target_shape(_select(sample[s.key], s, where, declared[s.key]["shape"]), s, where)
    return per_field


def episode_from_columns(
    columns: Mapping[str, np.ndarray],
    per_field: Mapping[str, list[FeatureSource]],
    *,
    task: str,
    phase_names: tuple[str, ...] | None,
    align_quaternions: bool,
) -> Demonstration:
    """Build one episode from its dataset columns (the one place that turns columns into a container).

    The importer calls it on the rows it read; the exporter calls it on the arrays it is about to write,
    so that a dataset written by lfd_torch is one :func:`import_lerobot` accepts.

    :param columns: dataset key -> ``(T, ...)`` array of this episode (``(T,)`` for LeRobot's ``(1,)``
        scalars), ``"timestamp"`` included.
    :param per_field: target field -> its sources (the first is used), see :func:`group_sources`.
    :param task: the episode's task string.
    :param phase_names: names of the phase labels (``None``: the container's default).
    :param align_quaternions: sign-align an EE quaternion sequence that flips hemisphere.
    :raises ValueError: or :class:`TypeError` from :class:`Demonstration`, naming the field.
    """
    kwargs: dict[str, Any] = {"timestamps": _torch(columns["timestamp"])}
    extras: dict[str, torch.Tensor] = {}
    for target, srcs in per_field.items():
        s = srcs[0]
        values = _select(columns[s.key], s, s.key, ())
        if target == "ee_pose":
            kwargs["ee_position"] = _torch(values[:, :3])
            kwargs["ee_quaternion"] = _torch(values[:, 3:])
        elif target in FRAME_FIELDS:
            kwargs[target] = _torch(values[0])
        elif target == "success":
            kwargs["success"] = values[-1]  # a numpy scalar: the container accepts bool / 0-1 integers only
        elif target.startswith("extras."):
            extras[target.removeprefix("extras.")] = _torch(values)
        elif target in _WIDTH_TARGETS and values.ndim == 1:
            kwargs[target] = _torch(values[:, None])
        elif target in STEP_FIELDS:  # done: bool or 0/1 integers only, as the container requires
            kwargs[target] = _torch(values)
    if "phase" in kwargs and phase_names is not None:
        kwargs["phase_names"] = phase_names
    if align_quaternions and "ee_quaternion" in kwargs:
        q = kwargs["ee_quaternion"]
        if q.shape[0] > 1 and bool(((q[1:] * q[:-1]).sum(-1) < 0).any()):
            kwargs["ee_quaternion"] = quat_make_continuous(q)
    return Demonstration(**kwargs, task=task, extras=extras)


def _build_episode(
    e: int,
    cols: dict[str, np.ndarray],
    lo: int,
    hi: int,
    per_field: dict[str, list[FeatureSource]],
    tasks: dict[int, str],
    phase_names: tuple[str, ...] | None,
    align_quaternions: bool,
    root: Path,
) -> Demonstration:
    task_index = int(cols["task_index"][lo])
    if task_index not in tasks:
        raise LeRobotFormatError(
            f"{root / _arrow.TASKS_PATH}: task_index {task_index} (episode {e}) not found"
        )
    try:
        return episode_from_columns(
            {k: v[lo:hi] for k, v in cols.items()},
            per_field,
            task=tasks[task_index],
            phase_names=phase_names,
            align_quaternions=align_quaternions,
        )
    except (ValueError, TypeError) as exc:
        raise LeRobotFormatError(f"{root}: episode {e}: {exc}") from exc


def _derive_frames(demos: list[Demonstration]) -> list[Demonstration]:
    ref = demos[0]
    if ref.ee_position is None:
        return demos

    def pose(d: Demonstration, i: int) -> Pose:
        assert d.ee_position is not None
        if d.ee_quaternion is not None:
            return Pose(d.ee_position[i].clone(), d.ee_quaternion[i].clone())
        return Pose(d.ee_position[i].clone(), torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=d.ee_position.dtype))

    switch: list[int | None] = []
    for d in demos:
        k = None
        if d.phase is not None and len(d) > 1:
            changes = torch.nonzero(d.phase[1:] != d.phase[:-1])
            k = int(changes[0]) + 1 if len(changes) else None
        switch.append(k)
    use_switch = ref.switch_pose is None and all(k is not None for k in switch)
    out = []
    for d, k in zip(demos, switch, strict=True):
        changes: dict[str, Any] = {}
        if d.initial_pose is None:
            changes["initial_pose"] = pose(d, 0)
        if d.goal_pose is None:
            changes["goal_pose"] = pose(d, len(d) - 1)
        if use_switch and k is not None:
            changes["switch_pose"] = pose(d, k)
        out.append(d.replace(**changes) if changes else d)
    return out
