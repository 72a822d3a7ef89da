"""Bulk, validated reads of a LeRobot v3.0 dataset's files with pyarrow (no lerobot import)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lfd_torch.data.schema import LeRobotFormatError

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
V21_CONVERTER = "python -m lerobot.datasets.v30.convert_dataset_v21_to_v30"
TABULAR_DTYPES = {
    "float16",
    "float32",
    "float64",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint8",
    "uint16",
    "uint32",
    "uint64",
    "bool",
}


def _v21_hint(root: Path) -> str:
    return (
        f"convert it to v3.0 with lerobot's converter (in place, offline): "
        f"{V21_CONVERTER} --repo-id=<owner/name> --root={root} --push-to-hub=false"
    )


def read_info(root: Path) -> dict[str, Any]:
    """``meta/info.json`` of a v3.0 dataset, with clear errors for a missing file or an old version."""
    path = root / INFO_PATH
    if not root.is_dir():
        from lfd_torch.data._scratch import missing_destination_hint

        hint = missing_destination_hint(root.absolute())
        if hint is not None:
            raise LeRobotFormatError(f"{root}: missing; {hint}")
        raise LeRobotFormatError(f"{root}: no such dataset directory")
    if not path.is_file():
        legacy = [p for p in ("meta/episodes.jsonl", "meta/tasks.jsonl") if (root / p).is_file()]
        hint = f"; it has {legacy}, the LeRobot v2.x layout: {_v21_hint(root)}" if legacy else ""
        raise LeRobotFormatError(f"{path}: missing; not a LeRobot dataset (meta/info.json is required){hint}")
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise LeRobotFormatError(f"{path}: unreadable JSON ({exc})") from exc
    version = str(info.get("codebase_version", ""))
    if version.startswith(("v1", "v2")):
        raise LeRobotFormatError(
            f"{path}: this is a LeRobot {version} dataset; lfd_torch reads the v3.0 format. {_v21_hint(root)}"
        )
    if not version.startswith("v3"):
        raise LeRobotFormatError(f"{path}: unsupported codebase_version {version!r} (expected 'v3.0')")
    for key in ("fps", "features"):
        if key not in info:
            raise LeRobotFormatError(f"{path}: missing required key {key!r}")
    for name, ft in info["features"].items():
        if not isinstance(ft, dict) or "dtype" not in ft or "shape" not in ft:
            raise LeRobotFormatError(f"{path}: feature {name!r} lacks 'dtype' / 'shape'")
        ft["shape"] = tuple(int(s) for s in ft["shape"])
    return info


def data_files(root: Path, info: dict[str, Any]) -> list[Path]:
    """The data parquet files, in chunk / file order."""
    template = info.get("data_path") or "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    pattern = template.replace("{chunk_index:03d}", "*").replace("{file_index:03d}", "*")
    files = sorted(root.glob(pattern))
    if not files:
        raise LeRobotFormatError(
            f"{root / template}: no data files match the data_path of {root / INFO_PATH}"
        )
    return files


def read_table(path: Path, columns: list[str] | None = None, what: str = "data file") -> pa.Table:
    """Read a parquet file, naming the file (and a missing column) in any error."""
    try:
        schema = pq.read_schema(path)
    except (OSError, pa.ArrowException) as exc:
        raise LeRobotFormatError(
            f"{path}: not a readable parquet {what} (truncated, or written without finalize()): {exc}"
        ) from exc
    if columns is not None:
        missing = [c for c in columns if c not in schema.names]
        if missing:
            raise LeRobotFormatError(f"{path}: feature(s) {missing} missing from this {what}")
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as exc:
        raise LeRobotFormatError(f"{path}: cannot read {what} (truncated or corrupt?): {exc}") from exc


def _flat_values(arr: pa.Array, path: Path, key: str) -> tuple[pa.Array, list[int]]:
    """Peel (fixed-size) list levels off ``arr``: returns the leaf values and the per-row sizes."""
    sizes: list[int] = []
    while True:
        if isinstance(arr, pa.ExtensionArray):
            arr = arr.storage
        t = arr.type
        if pa.types.is_fixed_size_list(t):
            sizes.append(t.list_size)
            arr = arr.flatten()
        elif pa.types.is_list(t) or pa.types.is_large_list(t):
            offsets = np.asarray(arr.offsets)
            lengths = np.diff(offsets)
            if len(lengths) and not np.all(lengths == lengths[0]):
                raise LeRobotFormatError(
                    f"{path}: feature {key!r} has rows of different lengths "
                    f"({int(lengths.min())}..{int(lengths.max())}); expected a fixed shape"
                )
            sizes.append(int(lengths[0]) if len(lengths) else 0)
            arr = arr.flatten()
        else:
            return arr, sizes


def column_to_numpy(
    col: pa.ChunkedArray | pa.Array, path: Path, key: str, shape: tuple[int, ...]
) -> np.ndarray:
    """A parquet column as a numpy array ``(N, *shape)``; ``(N,)`` for LeRobot's ``(1,)`` scalars.

    :raises LeRobotFormatError: for nulls or a shape that disagrees with ``meta/info.json``.
    """
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    n = len(arr)
    if arr.null_count:
        raise LeRobotFormatError(f"{path}: feature {key!r} has {arr.null_count} null values")
    leaf, sizes = _flat_values(arr, path, key)
    if leaf.null_count:
        raise LeRobotFormatError(f"{path}: feature {key!r} has {leaf.null_count} null elements")
    got = tuple(sizes)
    want = () if shape == (1,) and not sizes else shape
    if got != want and not (shape == (1,) and got == (1,)):
        raise LeRobotFormatError(
            f"{path}: feature {key!r} has per-frame shape {got or (1,)} but meta/info.json declares {shape}"
        )
    values = leaf.to_numpy(zero_copy_only=False)
    if shape == (1,):
        return values.reshape(n)
    return values.reshape(n, *shape)


def check_finite(values: np.ndarray, path: Path, key: str, episode_index: np.ndarray | None = None) -> None:
    """Raise naming ``path`` and ``key`` (and the episode) if a float feature holds NaN or inf."""
    if values.dtype.kind != "f":
        return
    finite = np.isfinite(values)
    if finite.all():
        return
    rows = np.flatnonzero(~finite.reshape(len(values), -1).all(axis=1))
    kind = "NaN" if np.isnan(values).any() else "infinite"
    where = f" (episode {int(episode_index[rows[0]])})" if episode_index is not None else ""
    raise LeRobotFormatError(
        f"{path}: feature {key!r} contains {kind} values in {len(rows)} frame(s), "
        f"first at row {int(rows[0])}{where}"
    )


def read_columns(
    root: Path,
    info: dict[str, Any],
    keys: list[str],
    check_nan: bool = True,
    paths: list[Path] | None = None,
) -> tuple[dict[str, np.ndarray], list[tuple[Path, int]]]:
    """Read ``keys`` from the data files (``paths``, default all) and concatenate them.

    :return: ``key -> (N, *shape)`` arrays (``(N,)`` for scalars) in file order, and ``(file, rows)``
        per file.
    """
    parts: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    files = []
    for path in paths if paths is not None else data_files(root, info):
        table = read_table(path, keys)
        ep = None
        if check_nan and "episode_index" in keys:
            ep = column_to_numpy(table.column("episode_index"), path, "episode_index", (1,))
        for k in keys:
            values = column_to_numpy(table.column(k), path, k, info["features"][k]["shape"])
            if check_nan:
                check_finite(values, path, k, ep)
            parts[k].append(values)
        files.append((path, table.num_rows))
    out = {}
    for k, v in parts.items():
        arr = np.concatenate(v) if len(v) > 1 else v[0]
        out[k] = arr if arr.flags.writeable else arr.copy()  # zero-copy arrow views are read-only
    return out, files


def read_table_schema(path: Path) -> pa.Schema:
    """The schema of a parquet file, naming the file in any error."""
    try:
        return pq.read_schema(path)
    except (OSError, pa.ArrowException) as exc:
        raise LeRobotFormatError(f"{path}: not a readable parquet file (truncated?): {exc}") from exc


def read_episodes_meta(
    root: Path, columns: list[str] | None = None, optional: list[str] | None = None
) -> pa.Table:
    """``meta/episodes/**.parquet`` concatenated and sorted by ``episode_index``; ``optional`` columns
    are read where the first file has them."""
    files = sorted((root / EPISODES_DIR).glob("chunk-*/file-*.parquet"))
    if not files:
        raise LeRobotFormatError(
            f"{root / EPISODES_DIR}: no episode metadata files (the dataset was not finalized, "
            "or is incomplete)"
        )
    cols = columns or ["episode_index", "length", "dataset_from_index", "dataset_to_index"]
    optional = [c for c in (optional or []) if c in read_table_schema(files[0]).names]
    tables = [read_table(f, cols + optional, what="episode metadata file") for f in files]
    table = pa.concat_tables(tables) if len(tables) > 1 else tables[0]
    return table.sort_by("episode_index")


def read_tasks(root: Path) -> dict[int, str]:
    """``task_index -> task string`` from ``meta/tasks.parquet`` (the task is the pandas index)."""
    path = root / TASKS_PATH
    if not path.is_file():
        raise LeRobotFormatError(f"{path}: missing (every LeRobot v3.0 dataset has a tasks table)")
    table = read_table(path, what="tasks file")
    if "task_index" not in table.column_names:
        raise LeRobotFormatError(f"{path}: no 'task_index' column")
    idx = table.column("task_index").to_pylist()
    names = [c for c in table.column_names if c != "task_index"]
    if "task" in names:
        tasks = table.column("task").to_pylist()
    elif names:
        tasks = table.column(names[0]).to_pylist()  # pandas index column, e.g. '__index_level_0__'
    else:
        raise LeRobotFormatError(f"{path}: no task string column")
    return {int(i): str(t) for i, t in zip(idx, tasks, strict=True)}
