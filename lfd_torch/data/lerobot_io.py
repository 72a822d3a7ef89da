"""LeRobot v3.0 import / export facade: :func:`export_lerobot`, :func:`import_lerobot`,
:func:`inspect_lerobot`. Importing this module does not import lerobot (export imports it when called;
import and inspect never need it)."""

from lfd_torch.data.inspect import inspect_lerobot
from lfd_torch.data.lerobot_export import export_lerobot, write_exact_stats
from lfd_torch.data.lerobot_import import import_lerobot
from lfd_torch.data.schema import DEFAULT_FEATURE_MAP, EXPORT_KEYS, LeRobotFormatError

__all__ = [
    "DEFAULT_FEATURE_MAP",
    "EXPORT_KEYS",
    "LeRobotFormatError",
    "export_lerobot",
    "import_lerobot",
    "inspect_lerobot",
    "write_exact_stats",
]
