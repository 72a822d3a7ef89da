"""The results schema of a run (``results.json``) and its provenance; extensible by later methods.

``results.json`` (``schema_version`` 2)::

    {
      "schema_version": 2,
      "complete": true,                    # every requested episode was rolled out
      "experiment": "two_phase_vs_tpgmm", "method": "two_phase", "seed": 0,
      "config": {...},                     # the resolved config of the run
      "config_hash": "sha256...",          # of the config without runtime / progress settings
      "provenance": {"package_version", "git_revision", "git_dirty", "python", "torch", "mujoco",
                     "hostname", "started_at", "finished_at"},
      "timing": {"record_s", "lerobot_io_s", "learn_s", "rollout_s", "total_s"},
      "dataset": {"path", "n_demos", "n_successful"},
      "conditions": {"retrieval": {"n_episodes": 9, "complete": true}, ...},
      "episodes": [EpisodeRecord, ...],    # the training records (stage "train", in the order they
                                           # happened), then one per evaluation episode
      "extensions": {}                     # method-specific run-level data (e.g. losses per update)
    }

An episode record (:class:`EpisodeRecord`, schema 2)::

    {"method", "condition", "seed", "episode", "stage": "train" | "eval", "success", "failure_reason",
     "return", "n_steps", "executed_path_length", "duration_s", "peak_force",
     "metrics": {"generated_path_length": ..., "corrections_used": ..., ...},   # aggregated by compare
     "extras": {...}}                                                           # kept, not aggregated

Schema 1 (before issue 11) had ``generated_path_length`` as a top-level key and no ``stage`` /
``return`` / ``n_steps`` / ``metrics``; :meth:`EpisodeRecord.from_dict` reads both, so ``compare``
aggregates old and new files together. Learning curves and episodes-to-success are derived from the
ordered ``stage="train"`` records (:mod:`lfd_torch.eval.compare`); a method adds per-episode numbers
under ``metrics`` and run-level data under ``extensions`` without a schema change.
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
    "REQUIRED_EPISODE_KEYS_V1",
    "STAGES",
    "EpisodeRecord",
    "RunResults",
    "provenance",
    "config_hash",
    "load_results",
    "PartialEpisodes",
]

SCHEMA_VERSION = 2

#: the per-episode keys every method writes (schema 2; ``return`` is the serialised ``episode_return``)
REQUIRED_EPISODE_KEYS = (
    "method",
    "condition",
    "seed",
    "episode",
    "stage",
    "success",
    "failure_reason",
    "return",
    "n_steps",
    "executed_path_length",
    "duration_s",
    "peak_force",
)

#: schema 1's per-episode keys (issue 5's record; read by :meth:`EpisodeRecord.from_dict`)
REQUIRED_EPISODE_KEYS_V1 = (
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

#: ``EpisodeRecord.stage`` values
STAGES = ("train", "eval")


@dataclass
class EpisodeRecord:
    """One episode, training or evaluation (schema 2).

    :ivar method: method name. :ivar condition: evaluation condition (``"train"`` for training
        episodes unless the method names its own). :ivar seed: run seed.
    :ivar episode: index within (stage, condition); training records are numbered in the order they
        happened (learning curves are read in that order).
    :ivar success: seated, no unexpected collision, no method stop (e.g. wrench band).
    :ivar failure_reason: ``"none"`` on success, else the first of: the method's stop reason
        (``"wrench_band"``, ``"plan_error"``), the env's (``"excessive_force"``,
        ``"physics_instability"``, ``"timeout"``, ``"unexpected_collision"``), ``"unexpected_collision"``
        (logged contact), ``"not_seated"`` (the method finished, part not seated).
    :ivar executed_path_length: length of the measured EE path [m].
    :ivar duration_s: simulated time from the start to success or the end of the episode [s].
    :ivar peak_force: peak contact force on the part [N] (10 ms low-pass, the env's ``max_force``).
    :ivar stage: ``"train"`` or ``"eval"``.
    :ivar episode_return: sum of the env's rewards (serialised as ``"return"``).
    :ivar n_steps: env steps of the episode.
    :ivar metrics: method-specific numbers the compare step aggregates (mean per method and condition),
        e.g. ``generated_path_length`` (LfD plans, seed 000 Tables 1-2), ``corrections_used``,
        ``model_error``.
    :ivar extras: further per-episode values, not aggregated (timings, collision pair, insertion depth,
        the method's diagnostics, ...).
    """

    method: str
    condition: str
    seed: int
    episode: int
    success: bool
    failure_reason: str
    executed_path_length: float
    duration_s: float
    peak_force: float
    stage: str = "eval"
    episode_return: float = float("nan")
    n_steps: int = 0
    metrics: dict[str, float] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"EpisodeRecord.stage must be one of {STAGES}, got {self.stage!r}")

    def as_dict(self) -> dict[str, Any]:
        """The record as written to ``results.json`` (``episode_return`` as ``"return"``)."""
        d = asdict(self)
        out = {k: d[k] for k in ("method", "condition", "seed", "episode", "stage")}
        out.update((k, d[k]) for k in ("success", "failure_reason"))
        out["return"] = d["episode_return"]
        out.update(
            (k, d[k])
            for k in ("n_steps", "executed_path_length", "duration_s", "peak_force", "metrics", "extras")
        )
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeRecord:
        """A record from its dict, schema 2 or schema 1 (schema 1: ``stage="eval"``, its
        ``generated_path_length`` in ``metrics``, ``n_steps`` from its extras, return unknown = NaN).

        :raises ValueError: a required key is missing.
        """
        if "stage" not in d and "return" not in d and "generated_path_length" in d:  # schema 1
            missing = [k for k in REQUIRED_EPISODE_KEYS_V1 if k not in d]
            if missing:
                raise ValueError(f"episode record (schema 1) misses {missing}")
            extras = dict(d.get("extras") or {})
            return cls(
                **{k: d[k] for k in REQUIRED_EPISODE_KEYS_V1 if k != "generated_path_length"},
                stage="eval",
                n_steps=int(extras.get("n_steps", 0) or 0),
                metrics={"generated_path_length": d["generated_path_length"]},
                extras=extras,
            )
        missing = [k for k in REQUIRED_EPISODE_KEYS if k not in d]
        if missing:
            raise ValueError(f"episode record misses {missing}")
        names = {f.name for f in fields(cls)} - {"episode_return"}
        kw = {k: v for k, v in d.items() if k in names}
        return cls(**kw, episode_return=d["return"])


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

    def load(self) -> dict[tuple[str, str, int], EpisodeRecord]:
        """The logged records of this config by ``(stage, condition, episode)``."""
        out: dict[tuple[str, str, int], EpisodeRecord] = {}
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
            out[(rec.stage, rec.condition, rec.episode)] = rec
        return out

    def append(self, rec: EpisodeRecord) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps({"config_hash": self.cfg_hash, "record": rec.as_dict()}, default=_json_default)
        with self.path.open("a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
