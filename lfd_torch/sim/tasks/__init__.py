"""Contact-realistic assembly tasks as Gymnasium envs (MuJoCo, primitives only, stiff contacts).

* :class:`PCBInsertionEnv` -- seed 000's two-phase PCB insertion (``lfd_torch/PCBInsertion-v0``);
* :class:`PegInHoleEnv` -- seed 003's peg-in-hole (``lfd_torch/PegInHole-v0``);
* :class:`SnapFitEnv` -- seed 002's snap-fit with spring-loaded latches (``lfd_torch/SnapFit-v0``).
* :class:`InsertRotateEnv` -- seed 001's lug into an L-shaped bayonet slot, then rotated to lock
  (``lfd_torch/InsertRotate-v0``, registered at the end of this module; ``lfd_torch/InsertRotateTight-v0``:
  the same with 0.5 mm clearance).

Shared behaviour (rates, monitoring, failure reasons, ``info`` keys, snapshots) is documented in
:mod:`lfd_torch.sim.tasks.base`; geometry and frames in :mod:`lfd_torch.sim.tasks.scenes`; contact
parameters in :mod:`lfd_torch.sim.tasks.contact`; what moves the part (the Panda or a robot-free
carrier) in :mod:`lfd_torch.sim.tasks.drivers`; contact-realism probes and measurements in
:mod:`lfd_torch.sim.tasks.realism`.

Measured on this machine (2026-12-14, mujoco 3.3.7, stiff contacts ``solref (0.004, 1)``,
``solimp (0.95, 0.99, 0.0005, 0.5, 2)``, elliptic cone, ``impratio`` 10, 1 kHz):

* **Tightest faithful clearance: 0.1 mm** (diametral) for the 15 mm peg. A held tilt jams 0.5-1 mm
  deeper than the rigid-body limit at every clearance (contact compliance, ~10-20 um
  interpenetration under the wedging forces): 15-25 % of the jam depth at 0.1-0.2 mm, 35-60 % at
  0.05 mm. The peg task uses 0.1 mm (steel, 15 mm) and 0.15 mm (aluminium, 30 mm); the PCB task
  the paper's 0.5 mm. Table in :mod:`~lfd_torch.sim.tasks.realism`.
* **Fixed-force baseline** (seed 003's "pure impedance control": ``f_d = [0, 0, 25 N, 0, 0]``
  through the admittance controller, lateral error within +-0.1 mm, random tilt axis, 5 episodes
  per angle, 20 s limit): success 100 % at 0, 1, 2 deg, 80 % at 3 deg, 0 % at 3.5, 4, 4.5, 5, 6, 7,
  8 deg (jammed 1-2 mm below the bore entry). **Jam threshold ~3-3.5 deg** (seed 003's real peg: 4
  deg), inside seed 003's +-4 deg training range and the 0-8 deg test range. With 0.2 mm clearance
  the threshold moved to 4.5-5 deg (100 % up to 4.5 deg, 0 % from 5 deg).
* Offsets beyond clearance + chamfer leave the peg on the rim; nominal insertions reach the floor.
* Snap-fit: with the stiff contacts the latches travel the full tooth protrusion (1.1 mm) and the
  snap needs ~30 N; with MuJoCo's defaults the cover is pushed ~0.2 mm *through* the teeth at a
  third of the force.
* Transfer peg (30 mm aluminium, 0.15 mm, friction 0.4): fixed-force success 100 % at 0 deg, 0-2 of
  3 at 2-3 deg, 0 % from 4 deg (the larger diameter tolerates less tilt for a similar clearance).
* Demonstrations (``record_demonstrations``, 20 per task, one process, CPU time over several runs):
  PCB 11 s, peg-in-hole 14 s, snap-fit 8 s; 20/20 successful each.
* Env physics steps/s with controller + monitor vs raw ``mj_step`` on the same states (2026-12-15,
  default action modes, ``benchmarks/bench_sim_rollouts.py``): 0.37-0.42x in free space for the PCB
  and peg envs, 0.68-0.72x for the snap-fit, 0.52-0.76x in contact; PCB with random pose actions in
  contact 0.26-0.30x (episodes end after ~4 physics steps, the env step's own work dominates).
  Before the compiled per-step kernels of issue 12: 0.16-0.20x free, 0.36-0.41x in contact.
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
from lfd_torch.sim.tasks.pcb_insertion import PCBInsertionEnv, PinMargins
from lfd_torch.sim.tasks.peg_in_hole import PEGS, PegInHoleEnv, PegWorkspace
from lfd_torch.sim.tasks.realism import fixed_force_baseline, geometric_jam_depth, push_peg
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
    "PinMargins",
    "PCBSpec",
    "PEGS",
    "PEG_ALU_30",
    "PEG_STEEL_15",
    "PandaDriver",
    "PegInHoleEnv",
    "PegWorkspace",
    "PegSpec",
    "STIFF_CONTACT",
    "SceneSpec",
    "SnapFitEnv",
    "SnapFitSpec",
    "TaskConfig",
    "euler_xyz_from_mat",
    "fixed_force_baseline",
    "geometric_jam_depth",
    "push_peg",
    "make_driver",
    "pcb_insertion_scene",
    "peg_in_hole_scene",
    "snap_fit_scene",
]

# seed 001's insert-and-rotate task (issue 13), registered here; seed 004's trunk tasks
# (lfd_torch/TrunkReach-v0, TrunkTrack-v0) register themselves when lfd_torch.sim.trunk is imported
import gymnasium as _gym  # noqa: E402

from lfd_torch.sim import trunk as _trunk  # noqa: E402,F401
from lfd_torch.sim.tasks.insert_rotate import InsertRotateEnv  # noqa: E402
from lfd_torch.sim.tasks.insert_rotate_scene import BayonetSpec, insert_rotate_scene  # noqa: E402

__all__ += ["InsertRotateEnv", "BayonetSpec", "insert_rotate_scene"]
if "lfd_torch/InsertRotate-v0" not in _gym.registry:
    _gym.register(
        id="lfd_torch/InsertRotate-v0",
        entry_point="lfd_torch.sim.tasks.insert_rotate:InsertRotateEnv",
        disable_env_checker=True,
        order_enforce=True,
    )
# the same task with the production receptacle, 0.5 mm clearance per direction (issue 13's tight
# variant: the demonstrations stay on the 2 mm prototype, InsertRotate-v0, which is unchanged; frozen)
if "lfd_torch/InsertRotateTight-v0" not in _gym.registry:
    _gym.register(
        id="lfd_torch/InsertRotateTight-v0",
        entry_point="lfd_torch.sim.tasks.insert_rotate:InsertRotateEnv",
        kwargs={"clearance": 0.0005},
        disable_env_checker=True,
        order_enforce=True,
    )
# PCB task v2 (issue 10: v1's teacher with a hold at the seat and its links' clearance check; frozen)
if "lfd_torch/PCBInsertion-v2" not in _gym.registry:
    _gym.register(
        id="lfd_torch/PCBInsertion-v2",
        entry_point="lfd_torch.sim.tasks.pcb_insertion:PCBInsertionEnv",
        kwargs={"version": "v2"},
        disable_env_checker=True,
        order_enforce=True,
    )
