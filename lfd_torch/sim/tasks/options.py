"""Checked ``reset(options=...)`` values of the task envs, and the numpy frame helpers they share."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_to_matrix

__all__ = [
    "EE_DOWN",
    "option_vector",
    "pose_option",
    "goal_option",
    "quat_to_mat",
    "quat_from_axis_angle",
    "euler_xyz_from_mat",
]

#: EE orientation pointing straight down with x = world x (w, x, y, z): pi about world x.
EE_DOWN = np.array([0.0, 1.0, 0.0, 0.0])

# ---------------------------------------------------------------------------------------------- math
# The quaternion helpers live in :mod:`lfd_torch.geometry.quat_np`; these names are kept for callers
# that import them from here.
quat_to_mat = quat_to_matrix
quat_from_axis_angle = axis_angle_to_quat


def euler_xyz_from_mat(m: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z (roll, pitch, yaw) Euler angles [rad] of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    This is the convention of seed 002's ``(alpha, beta, gamma)`` in this project (= SciPy
    ``Rotation.as_euler("xyz")``, lowercase = extrinsic); pitch in [-pi/2, pi/2], roll and yaw in
    (-pi, pi].
    """
    r = np.asarray(m, float)
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    if abs(r[2, 0]) < 1.0 - 1e-9:
        roll = np.arctan2(r[2, 1], r[2, 2])
        yaw = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = np.arctan2(-r[0, 1], r[1, 1])
    return np.array([roll, pitch, yaw])


# ------------------------------------------------------------------------------------- reset options
def option_vector(value: Any, name: str, size: int) -> np.ndarray:
    """``value`` as a finite float64 vector of shape ``(size,)``; ``ValueError`` naming ``name``."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from err
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def _option_pair(value: Any, name: str, what: str) -> tuple[Any, Any]:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"reset option {name!r} must be a pair {what}, got {value!r}")
    return value[0], value[1]


def pose_option(value: Any, name: str = "initial_pose") -> tuple[np.ndarray, np.ndarray]:
    """A ``(position (3,), quaternion (4,) w-x-y-z)`` reset option, checked: finite, non-zero
    quaternion (it is normalised where it is used). ``ValueError`` naming the option otherwise."""
    p, q = _option_pair(value, name, "(position (3,), quaternion (4,))")
    pos = option_vector(p, f"reset option {name!r} position", 3)
    quat = option_vector(q, f"reset option {name!r} quaternion", 4)
    if not np.linalg.norm(quat) > 1e-9:
        raise ValueError(f"reset option {name!r} quaternion must be non-zero, got {quat.tolist()}")
    return pos, quat


def goal_option(value: Any, name: str = "goal") -> tuple[np.ndarray, float]:
    """A ``(fixture position (3,), yaw [rad])`` reset option, checked (finite); ``ValueError`` naming
    the option otherwise."""
    p, yaw = _option_pair(value, name, "(fixture position (3,), yaw [rad])")
    pos = option_vector(p, f"reset option {name!r} position", 3)
    y = option_vector([yaw] if np.ndim(yaw) == 0 else yaw, f"reset option {name!r} yaw", 1)
    return pos, float(y[0])
