"""The results schema of a run (``results.json``) and its provenance; extensible by later methods.

``results.json`` (``schema_version`` 1)::

    {
      "schema_version": 1,
      "complete": true,                    # every requested episode was rolled out
      "experiment": "two_phase_vs_tpgmm", "method": "two_phase", "seed": 0,
      "config": {...},                     # the resolved config of the run
      "config_hash": "sha256...",          # of the config without runtime / progress settings
      "provenance": {"package_version", "git_revision", "git_dirty", "python", "torch", "mujoco",
                     "hostname", "started_at", "finished_at"},
      "timing": {"record_s", "lerobot_io_s", "fit_s", "rollout_s", "total_s"},
      "dataset": {"path", "n_demos", "n_successful"},
      "conditions": {"retrieval": {"n_episodes": 9, "complete": true}, ...},
      "episodes": [EpisodeRecord, ...],    # one per rolled-out episode (see EpisodeRecord)
      "extensions": {}                     # method-specific run-level data, e.g. "corrections",
    }                                      # "learning_curves": {name: [[step, value], ...]}

Readers (``compare``) use the required episode keys only and ignore unknown keys: a later method adds
per-episode values under ``EpisodeRecord.extras`` (e.g. ``corrections_used``) and run-level data under
``extensions`` without breaking this experiment's ``compare``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SCHEMA_VERSION",
    "REQUIRED_EPISODE_KEYS",
    "EpisodeRecord",
    "RunResults",
    "provenance",
    "config_hash",
    "load_results",
    "PartialEpisodes",
]

SCHEMA_VERSION = 1

#: the per-episode keys every method writes (issue 5's record)
REQUIRED_EPISODE_KEYS = (
    "method",
    "condition",
    "seed",
    "episode",
    "success",
    "failure_reason",
    "generated_path_length",
    "executed_path_length",
    "duration_s",
    "peak_force",
)


@dataclass
class EpisodeRecord:
    """One rolled-out episode.

    :ivar success: seated, no unexpected collision, no policy stop (e.g. wrench band).
    :ivar failure_reason: ``"none"`` on success, else the first of: the policy's stop reason
        (``"wrench_band"``), the env's (``"excessive_force"``, ``"physics_instability"``,
        ``"timeout"``, ``"unexpected_collision"``), ``"unexpected_collision"`` (logged contact),
        ``"not_seated"`` (plan finished, part not seated), ``"plan_error"``.
    :ivar generated_path_length: length of the planned position trajectory [m] (seed 000 Tables 1-2).
    :ivar executed_path_length: length of the measured EE path [m].
    :ivar duration_s: simulated time from the start to success or the end of the episode [s].
    :ivar peak_force: peak contact force on the part [N] (10 ms low-pass, the env's ``max_force``).
    :ivar extras: further per-episode values (timings, collision pair, insertion depth, ...; later
        methods: ``corrections_used`` ...).
    """

    method: str
    condition: str
    seed: int
    episode: int
    success: bool
    failure_reason: str
    generated_path_length: float
    executed_path_length: float
    duration_s: float
    peak_force: float
    extras: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeRecord:
        names = {f.name for f in fields(cls)}
        missing = [k for k in REQUIRED_EPISODE_KEYS if k not in d]
        if missing:
            raise ValueError(f"episode record misses {missing}")
        return cls(**{k: v for k, v in d.items() if k in names})


@dataclass
class RunResults:
    """The content of ``results.json`` (see the module docstring)."""

    experiment: str
    method: str
    seed: int
    config: dict[str, Any]
    config_hash: str
    provenance: dict[str, Any]
    complete: bool = False
    timing: dict[str, float] = field(default_factory=dict)
    dataset: dict[str, Any] = field(default_factory=dict)
    conditions: dict[str, dict[str, Any]] = field(default_factory=dict)
    episodes: list[EpisodeRecord] = field(default_factory=list)
    extensions: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["episodes"] = [e.as_dict() for e in self.episodes]
        return d

    def write(self, path: str | Path) -> Path:
        """Write atomically (a temp file renamed over ``path``): a kill never leaves half a file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.as_dict(), indent=1, default=_json_default))
        os.replace(tmp, path)
        return path


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def load_results(path: str | Path) -> dict[str, Any]:
    """Read a ``results.json`` as a dict (any schema version >= 1; unknown keys kept)."""
    d = json.loads(Path(path).read_text())
    if int(d.get("schema_version", 0)) < 1:
        raise ValueError(f"{path}: not an lfd_torch results file (schema_version missing)")
    return d


def config_hash(cfg: dict[str, Any], ignore: tuple[str, ...] = ("runtime", "eval.progress")) -> str:
    """SHA-256 of a resolved config dict without the keys that do not change results."""
    c = json.loads(json.dumps(cfg, default=str))
    for key in ignore:
        node = c
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(leaf, None)
    return hashlib.sha256(json.dumps(c, sort_keys=True).encode()).hexdigest()


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def provenance() -> dict[str, Any]:
    """Package version, git revision of the source tree (None when not a checkout), library versions."""
    import mujoco
    import torch

    import lfd_torch

    src = Path(lfd_torch.__file__).resolve().parent.parent
    rev = _git(["rev-parse", "HEAD"], src)
    dirty = None if rev is None else bool(_git(["status", "--porcelain", "--untracked-files=no"], src))
    try:
        from importlib.metadata import version

        pkg_version = version("lfd_torch")
    except Exception:  # pragma: no cover - not installed
        pkg_version = getattr(lfd_torch, "__version__", "unknown")
    return {
        "package_version": pkg_version,
        "git_revision": rev,
        "git_dirty": dirty,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
        "hostname": socket.gethostname(),
        "started_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


class PartialEpisodes:
    """Append-only JSON-lines log of finished episodes (``episodes.partial.jsonl``) for resuming.

    Each line carries the run's config hash; :meth:`load` returns only the records of the same
    config, so a changed config reruns everything.
    """

    def __init__(self, path: str | Path, cfg_hash: str) -> None:
        self.path = Path(path)
        self.cfg_hash = cfg_hash

    def load(self) -> dict[tuple[str, int], EpisodeRecord]:
        out: dict[tuple[str, int], EpisodeRecord] = {}
        if not self.path.exists():
            return out
        for line in self.path.read_text().splitlines():
            try:
                d = json.loads(line)
            except json.JSONDecodeError:  # a line cut by a kill
                continue
            if d.get("config_hash") != self.cfg_hash:
                continue
            rec = EpisodeRecord.from_dict(d["record"])
            out[(rec.condition, rec.episode)] = rec
        return out

    def append(self, rec: EpisodeRecord) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps({"config_hash": self.cfg_hash, "record": rec.as_dict()}, default=_json_default)
        with self.path.open("a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
