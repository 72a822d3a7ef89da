"""Demonstration data: containers, model-input helpers, and LeRobot v3.0 import / export.

Importing this package does not import lerobot: :meth:`DemonstrationSet.to_lerobot` imports it when
called; :meth:`DemonstrationSet.from_lerobot` and :func:`inspect_lerobot` read the files with pyarrow.
"""

from lfd_torch.data.demonstration import (
    FRAME_FIELDS,
    STEP_FIELDS,
    Demonstration,
    DemonstrationSet,
    Pose,
    align_quaternion_signs,
)
from lfd_torch.data.inspect import inspect_lerobot
from lfd_torch.data.lerobot_export import export_lerobot
from lfd_torch.data.lerobot_import import import_lerobot
from lfd_torch.data.model_inputs import (
    AlignedBatch,
    aligned_batch,
    demonstration_in_frame,
    project_points,
    resample,
    resample_demonstration,
    resample_quaternions,
    split_phases,
    task_frame_params,
)
from lfd_torch.data.schema import DEFAULT_FEATURE_MAP, EXPORT_KEYS, LeRobotFormatError
from lfd_torch.data.synthetic import synthetic_demonstration, synthetic_set

__all__ = [
    "DEFAULT_FEATURE_MAP",
    "EXPORT_KEYS",
    "FRAME_FIELDS",
    "STEP_FIELDS",
    "AlignedBatch",
    "Demonstration",
    "DemonstrationSet",
    "LeRobotFormatError",
    "Pose",
    "align_quaternion_signs",
    "aligned_batch",
    "demonstration_in_frame",
    "export_lerobot",
    "import_lerobot",
    "inspect_lerobot",
    "project_points",
    "resample",
    "resample_demonstration",
    "resample_quaternions",
    "split_phases",
    "synthetic_demonstration",
    "synthetic_set",
    "task_frame_params",
]
