"""Torque controllers for the simulated Panda (1 kHz, MuJoCo's own functions in the loop).

* :class:`CartesianImpedanceController` -- seed 000 eq. 10, online-switchable ``K`` / ``D``
  (:class:`ImpedanceGains`: ``approaching()`` 6000 N/m, ``assembling()`` 3000 N/m), null-space
  posture term, shortest-path quaternion error, full-angle log by default (``orientation_log``),
  feed-forward wrench in the project convention (:mod:`lfd_torch.sim.robot.wrench`).
* :class:`AdmittanceController` -- seed 003 eq. 1-3: desired 5-D wrench action, 125 Hz admittance
  over the 1 kHz impedance; a constant action is seed 003's "pure impedance control" baseline.
* :class:`JointImpedanceController` -- joint impedance + the joint-offset action of seed 002 eq. 2.

All write ``data.ctrl`` at the Panda actuators when called (``controller(data)``) and offer
``step(data, n)`` = ``n`` x (``mj_step1`` -> control -> ``mj_step2``).
"""

from lfd_torch.sim.controllers.admittance import (
    SEED003_ACTION_HIGH,
    SEED003_ACTION_LOW,
    SEED003_DAMPING,
    SEED003_MASS,
    AdmittanceController,
)
from lfd_torch.sim.controllers.base import TorqueController
from lfd_torch.sim.controllers.cartesian_impedance import CartesianImpedanceController, ImpedanceGains
from lfd_torch.sim.controllers.joint_impedance import (
    DEFAULT_JOINT_DAMPING,
    DEFAULT_JOINT_STIFFNESS,
    JointImpedanceController,
)

__all__ = [
    "AdmittanceController",
    "CartesianImpedanceController",
    "DEFAULT_JOINT_DAMPING",
    "DEFAULT_JOINT_STIFFNESS",
    "ImpedanceGains",
    "JointImpedanceController",
    "SEED003_ACTION_HIGH",
    "SEED003_ACTION_LOW",
    "SEED003_DAMPING",
    "SEED003_MASS",
    "TorqueController",
]
