"""Demonstration data: containers, model-input helpers, and LeRobot v3.0 import / export.

Importing this package does not import lerobot; :meth:`DemonstrationSet.to_lerobot`,
:meth:`DemonstrationSet.from_lerobot` and :mod:`lfd_torch.data.lerobot_io` import it when called.
"""

from lfd_torch.data.demonstration import (
    FRAME_FIELDS,
    STEP_FIELDS,
    Demonstration,
    DemonstrationSet,
    Pose,
    align_quaternion_signs,
)

__all__ = [
    "FRAME_FIELDS",
    "STEP_FIELDS",
    "Demonstration",
    "DemonstrationSet",
    "Pose",
    "align_quaternion_signs",
]
