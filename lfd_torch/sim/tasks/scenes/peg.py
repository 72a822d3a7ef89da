"""Peg-in-hole scene (seed 003 sec. 5.1): a round hole (ring of boxes, chamfer) and a cylindrical peg."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_torch.sim.tasks.contact import (
    STIFF_CONTACT,
    ContactParams,
    box,
    chamfer_ring,
    cylinder,
    ring_of_boxes,
)
from lfd_torch.sim.tasks.scenes.common import _TABLE, FIXTURE_BODY, PART_SITE, SceneSpec, _check_clearance

__all__ = ["PegSpec", "PEG_STEEL_15", "PEG_ALU_30", "peg_in_hole_scene"]


@dataclass(frozen=True)
class PegSpec:
    """A cylindrical peg and its hole.

    :param radius: peg radius [m].
    :param clearance: diametral clearance hole - peg [m].
    :param length: peg length [m] (from the tool tip to the peg tip).
    :param density: peg density [kg/m^3] (steel 7850, aluminium 2700).
    :param friction: sliding friction coefficient between peg and hole.
    :param depth: hole (bore) depth [m].
    :param chamfer: 45 degree lead-in chamfer width at the bore entry [m].
    :param n_segments: number of boxes approximating the round bore.
    :param material: name, for reports.
    """

    radius: float = 0.0075
    clearance: float = 0.0001
    length: float = 0.06
    density: float = 7850.0
    friction: float = 0.25
    depth: float = 0.035
    chamfer: float = 0.001
    n_segments: int = 32
    material: str = "steel"

    def __post_init__(self) -> None:
        _check_clearance("PegSpec", self.clearance)


#: Seed 003's first task: 15 mm steel peg, 0.1 mm diametral clearance (the tightest the stiff contacts
#: simulate faithfully, see :mod:`lfd_torch.sim.tasks.realism`; seed 003's parts had 0.02 mm).
PEG_STEEL_15 = PegSpec()
#: Seed 003's transfer task: 30 mm aluminium peg (0.15 mm clearance, higher friction, lighter).
PEG_ALU_30 = PegSpec(
    radius=0.015, clearance=0.00015, density=2700.0, friction=0.4, material="aluminium", n_segments=48
)


def peg_in_hole_scene(peg: PegSpec = PEG_STEEL_15, contact: ContactParams = STIFF_CONTACT) -> SceneSpec:
    """Round hole (ring of boxes, 45 degree chamfer) of depth ``peg.depth`` and a cylindrical peg.

    Fixture frame: origin on the hole axis at the *bore top* (z = 0, below the chamfer), bore from
    ``z = -depth`` to 0, floor under it. The part site is the peg tip; the fixture origin is therefore
    the place where the peg tip reaches depth 0, and insertion depth = ``-z`` of the tip in this frame.
    """
    R = peg.radius + peg.clearance / 2
    wall = 0.015
    H = peg.depth
    fr = f'friction="{peg.friction} 0.005 0.0001"'
    geoms = ring_of_boxes("hole_wall", R, wall, -H, 0.0, peg.n_segments, extra=fr)
    geoms += chamfer_ring("hole_chamfer", R, peg.chamfer, 0.0, peg.n_segments, extra=fr)
    ext = R + wall + 0.005
    geoms.append(box("hole_floor", (ext, ext, 0.005), (0, 0, -H - 0.005), extra=fr, rgba="0.45 0.45 0.5 1"))
    # the block sits on the table: fixture origin at height H + 0.01
    worldbody = _TABLE + (
        f'<body name="{FIXTURE_BODY}" pos="0.5 0 {H + 0.01}">\n'
        f'<site name="hole_site" pos="0 0 0" quat="0 1 0 0" size="0.003" group="4"/>\n'
        + "\n".join(geoms)
        + "\n</body>\n"
    )
    mass = np.pi * peg.radius**2 * peg.length * peg.density
    held = (
        cylinder(
            "peg",
            peg.radius,
            peg.length / 2,
            (0, 0, peg.length / 2),
            extra=f'mass="{mass:.6g}" {fr}',
            rgba="0.75 0.75 0.8 1" if peg.material == "steel" else "0.85 0.8 0.7 1",
        )
        + f'\n<site name="{PART_SITE}" pos="0 0 {peg.length}" size="0.002" group="4"/>'
    )
    return SceneSpec(
        worldbody_xml=worldbody,
        held_part_xml=held,
        fixture_pos=np.array([0.5, 0.0, H + 0.01]),
        part_offset=np.array([0.0, 0.0, peg.length]),
        target_prefixes=("hole_",),
        obstacle_prefixes=("table",),
        params={
            "radius": peg.radius,
            "clearance": peg.clearance,
            "depth": H,
            "chamfer": peg.chamfer,
            "mass": mass,
            "friction": peg.friction,
        },
        contact=contact,
    )
