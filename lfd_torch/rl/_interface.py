"""The method interface of issue 11 as the RL agents see it (a bridge until it is merged).

The experiment interface (``lfd_torch.eval.method``: ``Method``, ``EnvRequirements``, ``Budget``,
``EpisodeContext``, ``Observation``) is written on another branch. The agents here implement it by
duck typing (same method names and signatures), derive from its ``Method`` and take its value classes
from that module when it exists; before the merge they derive from ``object`` and fall back to the two
small value classes below, with the same fields.
At the merge this module reduces to the import (the lead deletes the fallback).

Training records are plain dicts in the serialised form of the schema-2 ``EpisodeRecord``
(``results.json`` keys, ``"return"`` for ``episode_return``): :func:`training_record` is the one place
that builds them, so ``EpisodeRecord.from_dict`` turns them into records.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

try:  # the interface branch (issue 11)
    from lfd_torch.eval.method import Budget, EnvRequirements  # type: ignore[import-not-found]
    from lfd_torch.eval.method import Method as MethodBase  # type: ignore[import-not-found]
except ImportError:  # pragma: no cover - exercised only before the merge
    #: the agents' base class: ``lfd_torch.eval.method.Method`` after the merge (the runner's
    #: ``build_method`` checks ``isinstance(method, Method)``), plain ``object`` before it
    MethodBase = object  # type: ignore[misc,assignment]

    @dataclass(frozen=True)
    class EnvRequirements:  # type: ignore[no-redef]
        """What a method needs from the env (same fields as ``lfd_torch.eval.method.EnvRequirements``)."""

        action_mode: str | None = None
        env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    @dataclass(frozen=True)
    class Budget:  # type: ignore[no-redef]
        """A learning budget; None = unlimited (same fields as ``lfd_torch.eval.method.Budget``)."""

        episodes: int | None = None
        env_steps: int | None = None
        wall_s: float | None = None

        def __post_init__(self) -> None:
            for name in ("episodes", "env_steps", "wall_s"):
                v = getattr(self, name)
                if v is not None and not v >= 0:
                    raise ValueError(f"Budget.{name} must be >= 0 or None, got {v!r}")


__all__ = ["Budget", "EnvRequirements", "MethodBase", "training_record"]


def training_record(
    *,
    method: str,
    seed: int,
    episode: int,
    success: bool,
    failure_reason: str,
    episode_return: float,
    n_steps: int,
    executed_path_length: float,
    duration_s: float,
    peak_force: float,
    metrics: Mapping[str, float] | None = None,
    extras: Mapping[str, Any] | None = None,
    condition: str = "train",
) -> dict[str, Any]:
    """One training episode as a schema-2 record dict (``stage="train"``; see the module docstring)."""
    return {
        "method": method,
        "condition": condition,
        "seed": int(seed),
        "episode": int(episode),
        "stage": "train",
        "success": bool(success),
        "failure_reason": str(failure_reason),
        "return": float(episode_return),
        "n_steps": int(n_steps),
        "executed_path_length": float(executed_path_length),
        "duration_s": float(duration_s),
        "peak_force": float(peak_force),
        "metrics": {k: float(v) for k, v in (metrics or {}).items()},
        "extras": dict(extras or {}),
    }
