"""How :class:`~lfd_torch.data.Demonstration` fields are named on disk in a LeRobot v3.0 dataset.

Feature keys follow LeRobot's conventions (``observation.state``, ``action``, ``next.reward``,
``next.done``) and add our own. Per-episode constants (task frames, success) are stored as per-frame
features repeated over the episode, as LeRobot has no per-episode feature slot. Nothing here imports
lerobot.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from lfd_torch.data.demonstration import FRAME_FIELDS, STEP_FIELDS

__all__ = [
    "DEFAULT_FEATURE_MAP",
    "EXPORT_KEYS",
    "LFD_META_PATH",
    "LeRobotFormatError",
    "FeatureSource",
    "parse_feature_map",
]

#: The sidecar file our exporter writes next to LeRobot's metadata (ignored by lerobot).
LFD_META_PATH = "meta/lfd_torch.json"

#: Container field -> LeRobot feature key written by the exporter.
EXPORT_KEYS: dict[str, str] = {
    "joint_positions": "observation.state",
    "joint_velocities": "observation.velocity",
    "joint_torques": "observation.effort",
    "ee_position": "observation.ee_position",
    "ee_quaternion": "observation.ee_quaternion",
    "wrench": "observation.wrench",
    "action": "action",
    "reward": "next.reward",
    "done": "next.done",
    "phase": "phase",
    "initial_pose": "episode.initial_pose",
    "goal_pose": "episode.goal_pose",
    "switch_pose": "episode.switch_pose",
    "success": "episode.success",
}

#: Default import mapping, dataset key -> container field. Used when ``features=None``; a key absent
#: from a dataset is skipped; when several keys map to one field the first present wins
#: (``episode.success`` before ``next.success``).
DEFAULT_FEATURE_MAP: dict[str, str] = {
    **{key: name for name, key in EXPORT_KEYS.items()},
    "next.success": "success",
}

#: Targets a mapping may name besides :data:`STEP_FIELDS`, :data:`FRAME_FIELDS` and ``extras.<name>``.
SPECIAL_TARGETS = ("ee_pose", "success", "extras")

_SOURCE_RE = re.compile(r"^(?P<key>[^\[\]]+?)(?:\[(?P<start>-?\d*):(?P<stop>-?\d*)\])?$")


class LeRobotFormatError(ValueError):
    """A LeRobot dataset on disk cannot be read: the message names the file and the feature."""


@dataclass(frozen=True)
class FeatureSource:
    """One entry of a resolved feature mapping.

    :param key: the dataset's feature key (e.g. ``"observation.state"``).
    :param target: the container field (``"joint_positions"``, ``"ee_pose"``, ``"extras.<name>"``, ...).
    :param start: first column taken along the feature's last axis (``None``: from the start).
    :param stop: end column, exclusive (``None``: to the end).

    Python's slice syntax, but never clipped: a bound past the feature's width (``state[5:20]`` of a
    14-wide feature) or before its first column, and an empty slice, raise
    :class:`LeRobotFormatError` naming the key and the sizes.
    """

    key: str
    target: str
    start: int | None = None
    stop: int | None = None

    @property
    def spec(self) -> str:
        """The source as written in a mapping, e.g. ``"observation.state[0:7]"``."""
        if self.start is None and self.stop is None:
            return self.key
        a = "" if self.start is None else str(self.start)
        b = "" if self.stop is None else str(self.stop)
        return f"{self.key}[{a}:{b}]"


def _to_plain_mapping(features: Any) -> dict[Any, Any]:
    if type(features).__module__.startswith("omegaconf"):
        from omegaconf import OmegaConf

        container = OmegaConf.to_container(features, resolve=True)
        if not isinstance(container, dict):
            raise TypeError(f"features: expected a mapping config, got {type(container).__name__}")
        return container
    if not isinstance(features, Mapping):
        raise TypeError(
            f"features: expected a dict or an omegaconf DictConfig, got {type(features).__name__}"
        )
    return dict(features)


def _valid_target(target: str) -> bool:
    if target in STEP_FIELDS or target in FRAME_FIELDS or target in SPECIAL_TARGETS:
        return True
    return target.startswith("extras.") and len(target) > len("extras.")


def parse_feature_map(features: Any) -> list[FeatureSource]:
    """Validate a user mapping ``{"dataset.key" or "dataset.key[a:b]": field}`` (dict or DictConfig).

    A value of ``None`` drops the key. ``"extras"`` keeps the feature under its own key in
    :attr:`Demonstration.extras`; ``"extras.<name>"`` under ``<name>``. ``"ee_pose"`` splits a 7-vector
    ``[x, y, z, qw, qx, qy, qz]`` into ``ee_position`` and ``ee_quaternion``.

    :raises ValueError: for an unknown field name, a malformed key or a field named twice.
    """
    out: list[FeatureSource] = []
    seen: dict[str, str] = {}
    for raw_key, target in _to_plain_mapping(features).items():
        if target is None:
            continue
        if not isinstance(raw_key, str) or not isinstance(target, str):
            raise TypeError(f"features: keys and values must be strings, got {raw_key!r}: {target!r}")
        m = _SOURCE_RE.match(raw_key.strip())
        if m is None:
            raise ValueError(f"features: malformed dataset key {raw_key!r} (use 'key' or 'key[start:stop]')")
        if target == "extras":
            target = f"extras.{m['key']}"
        if not _valid_target(target):
            allowed = (*STEP_FIELDS, *FRAME_FIELDS, "ee_pose", "success", "extras", "extras.<name>")
            raise ValueError(f"features: {raw_key!r} maps to unknown field {target!r}; fields are {allowed}")
        claimed = {target} if target != "ee_pose" else {"ee_position", "ee_quaternion"}
        for c in claimed:
            if c in seen or (c in ("ee_position", "ee_quaternion") and "ee_pose" in seen):
                raise ValueError(
                    f"features: field {c!r} is mapped twice ({seen.get(c, seen.get('ee_pose'))!r} "
                    f"and {raw_key!r})"
                )
            seen[c] = raw_key
        seen[target] = raw_key
        start = int(m["start"]) if m["start"] else None
        stop = int(m["stop"]) if m["stop"] else None
        out.append(FeatureSource(m["key"], target, start, stop))
    return out
