"""Export a :class:`~lfd_torch.data.DemonstrationSet` as a LeRobot v3.0 dataset, written by lerobot.

Layout (feature key, dtype, shape; ``J`` joints, ``A`` action width), present only where the set has the
field — see :data:`lfd_torch.data.schema.EXPORT_KEYS`::

    observation.state          float32 (J,)   joint_positions
    observation.velocity       float32 (J,)   joint_velocities
    observation.effort         float32 (J,)   joint_torques
    observation.ee_position    float32 (3,)   ee_position
    observation.ee_quaternion  float32 (4,)   ee_quaternion (w, x, y, z)
    observation.wrench         float32 (6,)   wrench [fx, fy, fz, tx, ty, tz]
    action                     float32 (A,)   action
    next.reward                float32 (1,)   reward
    next.done                  bool    (1,)   done
    phase                      int64   (1,)   phase (names in meta/lfd_torch.json)
    episode.initial_pose       float32 (7,)   [x, y, z, qw, qx, qy, qz], repeated on every frame
    episode.goal_pose          float32 (7,)   idem
    episode.switch_pose        float32 (7,)   idem
    episode.success            bool    (1,)   repeated on every frame
    <extras key>               float32 / int64 / bool, the extra's trailing shape ((T, 1) and (T,)
                               extras are both stored as LeRobot (1,) scalars and come back (T,))

plus LeRobot's own ``timestamp`` (our timestamps, float32), ``frame_index``, ``episode_index``, ``index``
and ``task_index``; the task text goes to ``meta/tasks.parquet``. ``meta/lfd_torch.json`` records the
field mapping and phase names. ``meta/stats.json`` and the per-episode stats in ``meta/episodes`` are
replaced by exact ones (:mod:`lfd_torch.data.stats`).
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from lfd_torch.data import _arrow, _scratch
from lfd_torch.data.demonstration import FRAME_FIELDS, STEP_FIELDS, Demonstration, DemonstrationSet
from lfd_torch.data.schema import DEFAULT_FEATURE_MAP, EXPORT_KEYS, LFD_META_PATH
from lfd_torch.data.stats import dataset_stats, feature_stats

__all__ = ["export_lerobot", "write_exact_stats"]

LFD_FORMAT_VERSION = 1
_RESERVED = {
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
    "task",
    *EXPORT_KEYS.values(),
    *DEFAULT_FEATURE_MAP,  # the importer maps these keys to fields: an extra there would change field
}
_NAMES: dict[str, list[str]] = {
    "ee_position": ["x", "y", "z"],
    "ee_quaternion": ["qw", "qx", "qy", "qz"],
    "wrench": ["fx", "fy", "fz", "tx", "ty", "tz"],
    **{f: ["x", "y", "z", "qw", "qx", "qy", "qz"] for f in FRAME_FIELDS},
}


@dataclass(frozen=True)
class _Column:
    key: str  # LeRobot feature key
    dtype: str  # numpy dtype string
    shape: tuple[int, ...]
    names: list[str] | None
    get: Callable[[Demonstration], np.ndarray]  # (T, *shape) for vectors, (T,) for (1,) scalars

    @property
    def scalar(self) -> bool:
        return self.shape == (1,)

    def feature(self) -> dict[str, Any]:
        return {"dtype": self.dtype, "shape": self.shape, "names": self.names}


def _np(t: torch.Tensor, dtype: str) -> np.ndarray:
    """A C-contiguous copy in the on-disk dtype (a copy: what is checked is what is written). A float64
    value beyond float32's range becomes inf here, which the export's finiteness check then refuses."""
    t = t.detach().cpu()
    if t.dtype == torch.bfloat16:  # numpy has no bfloat16; float32 holds it exactly
        t = t.float()
    with np.errstate(over="ignore"):
        return np.array(t.numpy(), dtype=dtype, order="C", copy=True)


def _dtype_of(t: torch.Tensor) -> str:
    if t.dtype == torch.bool:
        return "bool"
    return "float32" if t.is_floating_point() else "int64"


def _columns(ds: DemonstrationSet) -> list[_Column]:
    ref = ds[0]
    cols: list[_Column] = []
    for name in ref.present_fields():
        value: torch.Tensor = getattr(ref, name)
        dtype = {"done": "bool", "phase": "int64"}.get(name, "float32")
        shape = (1,) if value.ndim == 1 else (int(value.shape[1]),)
        names = _NAMES.get(name)
        if names is None and value.ndim == 2:
            prefix = "joint" if name.startswith("joint_") else name
            names = [f"{prefix}_{i}" for i in range(value.shape[1])]
        cols.append(
            _Column(
                EXPORT_KEYS[name], dtype, shape, names, lambda d, n=name, dt=dtype: _np(getattr(d, n), dt)
            )
        )
    for name in FRAME_FIELDS:
        if getattr(ref, name) is not None:
            cols.append(
                _Column(
                    EXPORT_KEYS[name],
                    "float32",
                    (7,),
                    _NAMES[name],
                    lambda d, n=name: np.tile(_np(getattr(d, n).to_vector(), "float32"), (len(d), 1)),
                )
            )
    if ref.success is not None:
        cols.append(
            _Column(EXPORT_KEYS["success"], "bool", (1,), None, lambda d: np.full(len(d), bool(d.success)))
        )
    for key, value in ref.extras.items():
        if key in _RESERVED or "/" in key:
            raise ValueError(f"to_lerobot: extras key {key!r} is reserved or contains '/'; rename it")
        dtype = _dtype_of(value)
        shape = (1,) if value.ndim == 1 else tuple(int(s) for s in value.shape[1:])
        cols.append(_Column(key, dtype, shape, None, lambda d, k=key, dt=dtype: _np(d.extras[k], dt)))
    return cols


def _identity(dataset: Any) -> Any:
    return dataset


@contextlib.contextmanager
def _lerobot_writer_context() -> Iterator[None]:
    """Around lerobot's writer: silence its per-episode ``datasets`` progress bars and its
    bool-histogram warning, and skip ``embed_images``.

    ``save_episode`` runs ``embed_images`` (``datasets.Dataset.map(embed_table_storage)`` row by row,
    ~1 ms per frame) on every episode; it only embeds image / audio / video bytes, and our datasets have
    none, so it is replaced by the identity for the duration of the export (100 x 1000 frames: minutes
    -> seconds). The parquet bytes are the same.
    """
    from datasets.utils import logging as ds_logging
    from lerobot.datasets import lerobot_dataset

    was_enabled = ds_logging.is_progress_bar_enabled()
    ds_logging.disable_progress_bar()
    original = lerobot_dataset.embed_images
    lerobot_dataset.embed_images = _identity
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"lerobot\.")
            warnings.filterwarnings("ignore", message=".*torchcodec.*")
            yield
    finally:
        lerobot_dataset.embed_images = original
        if was_enabled:
            ds_logging.enable_progress_bar()


@dataclass(frozen=True)
class _Episode:
    """One episode exactly as it will be written: ``columns`` maps feature key -> ``(T, *shape)`` array
    (``(T,)`` for ``(1,)`` scalars) and ``"timestamp"`` -> ``(T,)`` float32."""

    columns: dict[str, np.ndarray]
    task: str

    def __len__(self) -> int:
        return len(self.columns["timestamp"])


def _checked_episodes(
    ds: DemonstrationSet, tolerance_s: float | None
) -> tuple[DemonstrationSet, list[_Column], list[_Episode]]:
    """Validate ``ds`` as it is now and the arrays it becomes on disk, before anything is written.

    1. the container's own checks again (:meth:`DemonstrationSet.validate`): fields edited in place or
       reassigned since construction are caught here, by the constructor's rules;
    2. the arrays in their on-disk dtypes are turned back into containers by the importer's own code
       (:func:`~lfd_torch.data.lerobot_import.episode_from_columns`, with the mapping and phase names the
       importer will use, after its finiteness check): whatever :func:`import_lerobot` would refuse —
       float32 overflow to inf, float64 timestamps that collapse in float32 — is refused here;
    3. the timing check on the float32 timestamps, as LeRobot loads them.

    :return: the validated set, its columns, and the episodes to write.
    :raises ValueError: or :class:`TypeError`, ``"to_lerobot: episode <i>: <field>: <problem>"``.
    """
    from lfd_torch.data.lerobot_import import episode_from_columns, group_sources, resolve_feature_map

    checked = ds.validate(owner="to_lerobot")
    cols = _columns(checked)
    declared = {c.key: {"dtype": c.dtype, "shape": c.shape} for c in cols}
    sources, _ = resolve_feature_map({"features": declared}, None, Path("to_lerobot"))
    episodes: list[_Episode] = []
    rebuilt: list[Demonstration] = []
    per_field = None
    for i, demo in enumerate(checked):
        where = f"to_lerobot: episode {i}"
        columns = {"timestamp": _np(demo.timestamps, "float32"), **{c.key: c.get(demo) for c in cols}}
        for key, values in columns.items():
            _arrow.check_finite(values, f"{where}: as written (float32)", key)
        if per_field is None:
            per_field = group_sources(sources, {k: v[:1] for k, v in columns.items()}, declared, where)
        try:
            rebuilt.append(
                episode_from_columns(
                    columns,
                    per_field,
                    task=demo.task,
                    phase_names=checked[0].phase_names,
                    align_quaternions=False,
                )
            )
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"{where}: as written (float32): {exc}") from exc
        changed = _changed_fields(demo, rebuilt[-1])
        if changed:
            raise ValueError(
                f"{where}: {', '.join(changed)} would change on the way to disk; please report this "
                "(only float64 -> float32 rounding and (T, 1) extras coming back (T,) are expected)"
            )
        episodes.append(_Episode(columns, demo.task))
    written = DemonstrationSet(rebuilt, fps=checked.fps, robot_type=checked.robot_type)
    if tolerance_s is not None:
        try:
            written.check_timing(tolerance_s)
        except ValueError as exc:
            raise ValueError(f"to_lerobot: {exc}") from exc
    return checked, cols, episodes


def _changed_fields(expected: Demonstration, got: Demonstration) -> list[str]:
    """Fields of ``got`` (read back from the arrays to be written) that differ from ``expected`` beyond
    the documented conversions: floats rounded to float32, integers widened to int64, (T, 1) extras
    coming back (T,)."""

    def differs(a: torch.Tensor | None, b: torch.Tensor | None) -> bool:
        if a is None or b is None:
            return (a is None) != (b is None)
        if a.is_floating_point():
            a = a.float()
        if a.ndim == 2 and a.shape[1] == 1 and b.ndim == 1:
            a = a[:, 0]
        return (
            a.shape != b.shape
            or not torch.equal(a.to(b.dtype), b)
            or a.is_floating_point() != b.is_floating_point()
        )

    out = [f for f in ("timestamps", *STEP_FIELDS) if differs(getattr(expected, f), getattr(got, f))]
    for f in FRAME_FIELDS:
        a, b = getattr(expected, f), getattr(got, f)
        if (a is None) != (b is None) or (a is not None and differs(a.to_vector(), b.to_vector())):
            out.append(f)
    if expected.extras.keys() != got.extras.keys():
        out.append(f"extras keys {sorted(expected.extras)} -> {sorted(got.extras)}")
    else:
        out += [f"extras[{k!r}]" for k, v in expected.extras.items() if differs(v, got.extras[k])]
    for f in ("success", "task", "phase_names"):
        if getattr(expected, f) != getattr(got, f):
            out.append(f)
    return out


def _write_episode(lds: Any, episode: _Episode, cols: list[_Column]) -> None:
    data = episode.columns
    for t in range(len(episode)):
        frame: dict[str, Any] = {}
        for c in cols:
            v = data[c.key][t]
            frame[c.key] = v.reshape(1) if c.scalar else v
        frame["task"] = episode.task
        lds.add_frame(frame)
    # lerobot 0.4.4's add_frame rejects a "timestamp" key (validate_frame) and stamps frame_index / fps;
    # put our exact timestamps in its episode buffer. (1,) features are stored as scalar parquet columns,
    # which datasets can only encode from 0-d values under numpy 2, so hand it scalars.
    buf = lds.episode_buffer
    buf["timestamp"] = list(data["timestamp"])
    for c in cols:
        if c.scalar:
            buf[c.key] = list(data[c.key].reshape(len(episode)))
    lds.save_episode()


def _fit_list_depth(value: np.ndarray, typ: pa.DataType) -> Any:
    """``value`` as nested lists as deep as the arrow list type ``typ`` (lerobot flattens some)."""
    depth = 0
    while pa.types.is_list(typ) or pa.types.is_large_list(typ) or pa.types.is_fixed_size_list(typ):
        depth += 1
        typ = typ.value_type
    if depth == 0:
        return value.reshape(-1)[0].item()
    return value.reshape(*value.shape[: depth - 1], -1).tolist() if value.ndim >= depth else value.tolist()


def write_exact_stats(root: Path) -> None:
    """Replace ``meta/stats.json`` and the ``stats/*`` columns of ``meta/episodes`` with exact values.

    :param root: a finalized LeRobot v3.0 dataset directory (tabular features only are recomputed;
        image / video stats are left as lerobot wrote them).
    """
    from lerobot.datasets.utils import write_stats

    info = _arrow.read_info(root)
    keys = [k for k, ft in info["features"].items() if ft["dtype"] in _arrow.TABULAR_DTYPES]
    columns, _ = _arrow.read_columns(root, info, keys, check_nan=False)
    stats_path = root / _arrow.STATS_PATH
    old = json.loads(stats_path.read_text()) if stats_path.is_file() else {}
    new = dataset_stats(columns)
    merged = {**{k: v for k, v in old.items() if k not in new}, **new}
    write_stats(merged, root)

    order = np.argsort(columns["index"], kind="stable")
    ep_sorted = columns["episode_index"][order]
    for path in sorted((root / _arrow.EPISODES_DIR).glob("chunk-*/file-*.parquet")):
        table = pq.read_table(path)
        eps = table.column("episode_index").to_numpy()
        per_ep = {}
        for e in eps:
            lo, hi = np.searchsorted(ep_sorted, [e, e + 1])
            rows = order[lo:hi]
            per_ep[int(e)] = {k: feature_stats(columns[k][rows]) for k in keys}
        for i, name in enumerate(table.column_names):
            parts = name.split("/")
            if len(parts) != 3 or parts[0] != "stats" or parts[1] not in keys:
                continue
            _, key, stat = parts
            typ = table.schema.field(i).type
            values = [_fit_list_depth(per_ep[int(e)][key][stat], typ) for e in eps]
            table = table.set_column(i, name, pa.array(values, type=typ))
        pq.write_table(table, path)


def _write_sidecar(root: Path, ds: DemonstrationSet) -> None:
    ref = ds[0]
    fields = {EXPORT_KEYS[f]: f for f in (*ref.present_fields(), *ref.frames())}
    if ref.success is not None:
        fields[EXPORT_KEYS["success"]] = "success"
    for key in ref.extras:
        fields[key] = f"extras.{key}"
    meta = {
        "format": "lfd_torch.demonstration",
        "version": LFD_FORMAT_VERSION,
        "fields": fields,
        "phase_names": list(ref.phase_names) if ref.phase_names is not None else None,
        "frames": list(ref.frames()),
        "wrench": "contact wrench on the end effector [fx, fy, fz, tx, ty, tz], world frame, about the TCP, "
        "held part's weight removed",
        "quaternion": "w, x, y, z",
    }
    (root / LFD_META_PATH).write_text(json.dumps(meta, indent=2))


def _swap_into_place(new: Path, dest: Path, scratch: Path) -> None:
    """Rename ``new`` to ``dest``; an existing ``dest`` is moved into ``scratch`` first and restored if the
    rename fails. Both live in ``dest``'s parent, so each rename is atomic; a kill between the two leaves
    ``dest`` absent and the old dataset in ``scratch / "previous"``, which the next export restores
    (:func:`lfd_torch.data._scratch.recover`) and an import names."""
    if dest.exists():
        backup = scratch / "previous"
        os.rename(dest, backup)
        try:
            os.rename(new, dest)
        except BaseException:
            os.rename(backup, dest)
            raise
    else:
        os.rename(new, dest)


def export_lerobot(
    ds: DemonstrationSet,
    root: str | Path,
    repo_id: str = "local/lfd_torch",
    *,
    overwrite: bool = False,
    tolerance_s: float | None = 1e-4,
    progress: bool = False,
) -> Path:
    """Write ``ds`` as a LeRobot v3.0 dataset at ``root`` with ``LeRobotDataset.create`` /
    ``add_frame`` / ``save_episode`` / ``finalize``.

    Atomic: the dataset is built in a hidden temporary directory ``.<name>.tmp-*`` next to ``root`` and
    renamed into place at the end; on any error (also mid-episode) ``finalize`` still runs, the temporary
    directory is removed and ``root`` keeps its previous content (or stays absent). After a kill, the next
    export to ``root`` removes the stale temporary directories of ``root`` and, if the kill fell between
    the two renames of the swap (``root`` absent), first restores the previous dataset, with a warning
    (see :mod:`lfd_torch.data._scratch`). Lossless: float32 tensors,
    timestamps, episode boundaries, task strings, phases, frames and success come back bit-identical
    through :func:`~lfd_torch.data.lerobot_import.import_lerobot`; float64 fields are rounded to float32
    (LeRobot's dtype). Stats are exact (see :mod:`lfd_torch.data.stats`).

    Validated before anything is written: the set's own checks run again on its current values (a field
    edited in place or reassigned since construction is refused, never converted), then the arrays to be
    written are read back into containers by the importer's own code, so a dataset this writes is one
    :func:`~lfd_torch.data.lerobot_import.import_lerobot` reads, with the same values. On a refusal
    nothing is created or changed on disk.

    :param ds: a non-empty set.
    :param root: destination directory.
    :param repo_id: LeRobot repo id recorded in the dataset (``LeRobotDataset(repo_id, root=root)``).
    :param overwrite: replace an existing ``root`` (atomically); otherwise an existing ``root`` raises.
    :param tolerance_s: require timestamps to step by ``1 / fps`` within this many seconds (LeRobot's
        ``delta_timestamps`` windows rely on it); ``None`` skips the check.
    :param progress: show a tqdm bar over episodes.
    :return: ``root`` as an absolute path.
    """
    if len(ds) == 0:
        raise ValueError("to_lerobot: the DemonstrationSet is empty")
    dest = Path(root).expanduser().absolute()
    checked, cols, to_write = _checked_episodes(ds, tolerance_s)  # before anything is written
    _scratch.recover(dest)  # restore dest from an interrupted swap; remove stale scratch folders
    if dest.exists() and not overwrite:
        raise FileExistsError(f"to_lerobot: {dest} exists; pass overwrite=True to replace it")
    if dest.exists() and not (dest / _arrow.INFO_PATH).is_file():
        raise FileExistsError(
            f"to_lerobot: {dest} exists and is not a LeRobot dataset; refusing to replace it"
        )
    dest.parent.mkdir(parents=True, exist_ok=True)
    scratch = _scratch.create_scratch(dest)
    tmp = scratch / "dataset"
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        with _lerobot_writer_context():
            lds = LeRobotDataset.create(
                repo_id,
                fps=checked.fps,
                features={c.key: c.feature() for c in cols},
                root=tmp,
                robot_type=checked.robot_type,
                use_videos=False,
            )
            try:
                episodes: Iterable[_Episode] = to_write
                if progress:
                    from tqdm.auto import tqdm

                    episodes = tqdm(to_write, desc=f"export {dest.name}", unit="episode")
                for episode in episodes:
                    _write_episode(lds, episode, cols)
            finally:
                lds.finalize()
        write_exact_stats(tmp)
        _write_sidecar(tmp, checked)
        _swap_into_place(tmp, dest, scratch)
    finally:
        _scratch.remove_scratch(scratch)
    return dest
