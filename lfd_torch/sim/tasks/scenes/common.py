"""What every task scene shares: :class:`SceneSpec`, the frame names, the table, the floating carrier."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams, fmt, mjcf_header

__all__ = ["SceneSpec", "floating_scene_xml", "FIXTURE_BODY", "PART_SITE"]

FIXTURE_BODY = "fixture"
PART_SITE = "part_site"
_TABLE = (
    '<geom name="table" type="box" size="0.8 0.8 0.02" pos="0.3 0 -0.02" rgba="0.78 0.74 0.68 1"/>\n'
    '<light name="key" pos="0.4 -0.6 1.5" dir="0 0.4 -1" diffuse="0.8 0.8 0.8" castshadow="true"/>\n'
    '<light name="fill" pos="0.6 0.6 1.2" dir="-0.2 -0.4 -1" diffuse="0.4 0.4 0.4" castshadow="false"/>\n'
)


def _check_clearance(owner: str, clearance: float) -> None:
    """A clearance is a finite gap >= 0 [m]; anything else is an error naming it."""
    try:
        ok = math.isfinite(float(clearance)) and float(clearance) >= 0.0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{owner}.clearance must be a finite gap >= 0 [m], got {clearance!r}")


@dataclass
class SceneSpec:
    """Everything a task env needs to compile and interpret its scene.

    :ivar worldbody_xml: children of ``<worldbody>`` (table, lights, fixture body, obstacles).
    :ivar held_part_xml: contents of the held-part body in the end-effector frame.
    :ivar contact_xml: children of ``<contact>`` (exclusions of fixture/latch pairs).
    :ivar fixture_pos: default fixture position in the world [m], shape (3,).
    :ivar fixture_yaw: default fixture yaw about world z [rad].
    :ivar part_offset: position of the part site in the EE frame [m], shape (3,).
    :ivar target_prefixes: geom-name prefixes of the fixture features the part may touch inside the
        assembly zone (hole walls, chamfers, case, holder, pins, latches).
    :ivar obstacle_prefixes: geom-name prefixes of obstacles: any contact with them is unexpected.
    :ivar params: task numbers (clearance, depth, ...) for documentation and success checks.
    :ivar contact: contact parameters written into the ``<option>`` / ``<default>`` header.
    """

    worldbody_xml: str
    held_part_xml: str
    contact_xml: str = ""
    fixture_pos: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.0, 0.0]))
    fixture_yaw: float = 0.0
    part_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    target_prefixes: tuple[str, ...] = ()
    obstacle_prefixes: tuple[str, ...] = ()
    params: dict[str, float] = field(default_factory=dict)
    contact: ContactParams = STIFF_CONTACT
    extra_xml: str = ""

    def option_xml(self) -> str:
        """``<option>`` element with this scene's contact settings."""
        c = self.contact
        return (
            f'<option timestep="{c.timestep}" integrator="{c.integrator}" cone="{c.cone}" '
            f'impratio="{c.impratio}" noslip_iterations="{c.noslip_iterations}" gravity="0 0 -9.81"/>'
        )

    def default_xml(self) -> str:
        """Top-level ``<geom>`` default with this scene's contact settings (class ``main``)."""
        c = self.contact
        return (
            f'<geom solref="{fmt(*c.solref)}" solimp="{fmt(*c.solimp)}" margin="{c.margin}" '
            f'friction="{fmt(*c.friction)}"/>'
        )


def floating_scene_xml(
    spec: SceneSpec,
    pos: np.ndarray,
    quat: np.ndarray,
    *,
    carrier_mass: float = 1.0,
    carrier_inertia: float = 0.01,
) -> str:
    """MJCF of the task scene with the held part on a free-floating carrier instead of the Panda.

    The carrier (body ``held_part`` with a free joint and site ``ee_site`` at its origin) has a
    robot-like reflected mass / inertia so a Cartesian impedance applied through ``xfrc_applied`` is
    stable at 1 kHz. Used by the contact-realism tests and :class:`FloatingDriver`.
    """
    return f"""<mujoco model="lfd_torch_floating">
<compiler angle="radian" autolimits="true"/>
{mjcf_header(spec.contact)}
<size memory="32M"/>
<visual><global offwidth="640" offheight="480"/></visual>
<worldbody>
{spec.worldbody_xml}
<body name="held_part" pos="{fmt(*pos)}" quat="{fmt(*quat)}">
<freejoint name="carrier"/>
<inertial pos="0 0 0" mass="{carrier_mass}" diaginertia="{fmt(*([carrier_inertia] * 3))}"/>
<site name="ee_site" pos="0 0 0" size="0.004" group="4"/>
{spec.held_part_xml}
</body>
</worldbody>
<contact>{spec.contact_xml}</contact>
{spec.extra_xml}
</mujoco>"""
