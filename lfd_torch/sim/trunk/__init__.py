"""A continuum trunk robot after Festo's Bionic Handling Assistant (seed 004) in MuJoCo.

* :mod:`~lfd_torch.sim.trunk.model` -- the chain-of-links model with tendon "air chambers" and the
  constant-curvature kinematics it is compared with;
* :mod:`~lfd_torch.sim.trunk.env` -- ``lfd_torch/TrunkReach-v0`` and ``lfd_torch/TrunkTrack-v0``
  (registered on import), the task-space controller and the compliance mode;
* :mod:`~lfd_torch.sim.trunk.teacher` -- the scripted kinesthetic teacher, compliance and
  posture-hold measurements, the demonstration recorder (``record_demonstrations("trunk_reach", ...)``);
* :mod:`~lfd_torch.sim.trunk.conditions` -- the evaluation conditions ``trunk_retrieval`` /
  ``trunk_novel``.
"""

from __future__ import annotations

import gymnasium as gym

from lfd_torch.sim.trunk.env import (
    NOMINAL_GOAL,
    NOMINAL_START,
    TrunkConfig,
    TrunkEnvBase,
    TrunkReachEnv,
    TrunkTrackEnv,
    cc_lengths,
)
from lfd_torch.sim.trunk.model import TrunkSpec, build_trunk_model, constant_curvature_fk, trunk_mjcf

__all__ = [
    "NOMINAL_GOAL",
    "NOMINAL_START",
    "TRUNK_ENV_IDS",
    "TrunkConfig",
    "TrunkEnvBase",
    "TrunkReachEnv",
    "TrunkSpec",
    "TrunkTrackEnv",
    "build_trunk_model",
    "cc_lengths",
    "constant_curvature_fk",
    "trunk_mjcf",
]

#: task name -> Gymnasium id
TRUNK_ENV_IDS: dict[str, str] = {
    "trunk_reach": "lfd_torch/TrunkReach-v0",
    "trunk_track": "lfd_torch/TrunkTrack-v0",
}

for _id, _entry in (
    ("lfd_torch/TrunkReach-v0", "lfd_torch.sim.trunk.env:TrunkReachEnv"),
    ("lfd_torch/TrunkTrack-v0", "lfd_torch.sim.trunk.env:TrunkTrackEnv"),
):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, disable_env_checker=True, order_enforce=True)
