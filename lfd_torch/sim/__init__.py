"""Simulated assembly in MuJoCo: the Panda, its controllers, three assembly tasks, demonstrators.

Importing this package registers the Gymnasium ids

* ``lfd_torch/PCBInsertion-v0`` -> :class:`~lfd_torch.sim.tasks.PCBInsertionEnv` (seed 000),
* ``lfd_torch/PCBInsertion-v1`` -> the same class with ``version="v1"`` (the fixture's lead-ins and
  margins, the assembly-zone speed limit; :mod:`lfd_torch.sim.tasks.pcb_insertion`),
* ``lfd_torch/PCBInsertion-v2`` -> ``version="v2"`` (v1 with the teacher's hold at the seat and its
  links' clearance check; registered in :mod:`lfd_torch.sim.tasks`),
* ``lfd_torch/PegInHole-v0`` -> :class:`~lfd_torch.sim.tasks.PegInHoleEnv` (seed 003),
* ``lfd_torch/SnapFit-v0`` -> :class:`~lfd_torch.sim.tasks.SnapFitEnv` (seed 002),

(``gymnasium.make(id, **kwargs)`` passes the env's keyword arguments and
:class:`~lfd_torch.sim.tasks.TaskConfig` fields) and exports :func:`record_demonstrations`.
The envs handle their own time limit (``truncated`` with ``failure_reason == "timeout"``), so no
``TimeLimit`` wrapper is added. Nothing here imports lerobot.

Robot, controllers, kinematics and rendering: :mod:`lfd_torch.sim.robot`,
:mod:`lfd_torch.sim.controllers`, :mod:`lfd_torch.sim.kinematics`, :mod:`lfd_torch.sim.render`.
"""

from __future__ import annotations

import gymnasium as gym

from lfd_torch.sim.demonstrators import record_demonstrations
from lfd_torch.sim.tasks import PCBInsertionEnv, PegInHoleEnv, SnapFitEnv

__all__ = ["record_demonstrations", "PCBInsertionEnv", "PegInHoleEnv", "SnapFitEnv", "ENV_IDS"]

#: Gymnasium ids registered on import.
ENV_IDS: dict[str, str] = {
    "pcb_insertion": "lfd_torch/PCBInsertion-v0",
    "peg_in_hole": "lfd_torch/PegInHole-v0",
    "snap_fit": "lfd_torch/SnapFit-v0",
}

_ENTRY = {
    "lfd_torch/PCBInsertion-v0": "lfd_torch.sim.tasks.pcb_insertion:PCBInsertionEnv",
    "lfd_torch/PegInHole-v0": "lfd_torch.sim.tasks.peg_in_hole:PegInHoleEnv",
    "lfd_torch/SnapFit-v0": "lfd_torch.sim.tasks.snap_fit:SnapFitEnv",
}
for _id, _entry in _ENTRY.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, disable_env_checker=True, order_enforce=True)
if "lfd_torch/PCBInsertion-v1" not in gym.registry:
    gym.register(
        id="lfd_torch/PCBInsertion-v1",
        entry_point="lfd_torch.sim.tasks.pcb_insertion:PCBInsertionEnv",
        kwargs={"version": "v1"},
        disable_env_checker=True,
        order_enforce=True,
    )
