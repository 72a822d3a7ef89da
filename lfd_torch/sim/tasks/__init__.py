"""Contact-realistic assembly tasks as Gymnasium envs (MuJoCo, primitives only, stiff contacts).

* :class:`PCBInsertionEnv` -- seed 000's two-phase PCB insertion (``lfd_torch/PCBInsertion-v0``);
* :class:`PegInHoleEnv` -- seed 003's peg-in-hole (``lfd_torch/PegInHole-v0``);
* :class:`SnapFitEnv` -- seed 002's snap-fit with spring-loaded latches (``lfd_torch/SnapFit-v0``).

Shared behaviour (rates, monitoring, failure reasons, ``info`` keys) is documented in
:mod:`lfd_torch.sim.tasks.base`; geometry and frames in :mod:`lfd_torch.sim.tasks.scenes`; contact
parameters in :mod:`lfd_torch.sim.tasks.contact`; contact-realism measurements (clearance study, tilt
jamming against the geometric limit, fixed-force baseline) in :mod:`lfd_torch.sim.tasks.realism`.
"""

from lfd_torch.sim.tasks.base import (
    EE_DOWN,
    AssemblyEnv,
    CollisionEvent,
    FailureReason,
    TaskConfig,
    euler_xyz_from_mat,
)
from lfd_torch.sim.tasks.contact import DEFAULT_CONTACT, STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.drivers import FloatingDriver, PandaDriver, make_driver
from lfd_torch.sim.tasks.pcb_insertion import PCBInsertionEnv
from lfd_torch.sim.tasks.peg_in_hole import PEGS, PegInHoleEnv
from lfd_torch.sim.tasks.scenes import (
    PEG_ALU_30,
    PEG_STEEL_15,
    PCBSpec,
    PegSpec,
    SceneSpec,
    SnapFitSpec,
    pcb_insertion_scene,
    peg_in_hole_scene,
    snap_fit_scene,
)
from lfd_torch.sim.tasks.snap_fit import SnapFitEnv

__all__ = [
    "AssemblyEnv",
    "CollisionEvent",
    "ContactParams",
    "DEFAULT_CONTACT",
    "EE_DOWN",
    "FailureReason",
    "FloatingDriver",
    "PCBInsertionEnv",
    "PCBSpec",
    "PEGS",
    "PEG_ALU_30",
    "PEG_STEEL_15",
    "PandaDriver",
    "PegInHoleEnv",
    "PegSpec",
    "STIFF_CONTACT",
    "SceneSpec",
    "SnapFitEnv",
    "SnapFitSpec",
    "TaskConfig",
    "euler_xyz_from_mat",
    "make_driver",
    "pcb_insertion_scene",
    "peg_in_hole_scene",
    "snap_fit_scene",
]
