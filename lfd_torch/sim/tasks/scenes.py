"""Scene builders of the three assembly tasks: primitives only, stiff contacts.

Every builder returns a :class:`SceneSpec`: the task's ``<worldbody>`` children (table, fixture,
obstacles, cameras, lights), the held part (written in the end-effector frame of
:mod:`lfd_torch.sim.robot`: z axis along the tool, pointing *down* at the nominal pose), contact
exclusions, and the names the env needs (fixture body, part site, expected-contact geoms).

Frames
------
* **World**: robot base at the origin on a table whose top is ``z = 0``; z up.
* **Fixture frame** (body ``fixture``): origin at the *goal point of the part site* (the point on
  the held part that must reach the goal: the peg tip at the goal depth, the board's / cover's
  bottom centre when seated); z up. Moving the fixture (``model.body_pos`` / ``body_quat``) moves
  the goal.
* **Goal frame** (what demonstrations record as ``goal_pose``): the end-effector (``ee_site``) pose
  when the part is at the goal, = fixture frame rotated by pi about x (EE z down), shifted up by the
  part-site offset.

The same held-part XML is used with the Panda (:func:`lfd_torch.sim.robot.panda.build_scene_xml`)
and with the robot-free *floating* carrier (:func:`floating_scene_xml`) that the contact-realism
tests use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_torch.sim.tasks.contact import (
    STIFF_CONTACT,
    ContactParams,
    box,
    chamfer_ring,
    cylinder,
    fmt,
    mjcf_header,
    ring_of_boxes,
)

__all__ = [
    "SceneSpec",
    "PegSpec",
    "PEG_STEEL_15",
    "PEG_ALU_30",
    "peg_in_hole_scene",
    "PCBSpec",
    "pcb_insertion_scene",
    "SnapFitSpec",
    "snap_fit_scene",
    "floating_scene_xml",
    "FIXTURE_BODY",
    "PART_SITE",
]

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


# --------------------------------------------------------------------------------------------------
# Peg-in-hole (seed 003 sec. 5.1)
# --------------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------------
# PCB insertion (seed 000 sec. 3.1)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PCBSpec:
    """Board, case, holder and locating-pin dimensions (all [m]).

    :param length / width / thickness: board size (x, y, z).
    :param clearance: total clearance board-to-case (y), notch-to-pin (x, y) and in the holder slot
        (z) -- 0.5 mm nominal, as in seed 000.
    :param slide: distance the board slides under the holder lip after entering the case.
    :param pin_height: locating pins above the seat.
    :param lip_length: length of the holder lip over the board's +x end.
    :param wall_height: case wall height above the seat.
    :param lead_in: 45 degree chamfer on the inner top edges of the case's long walls.
    :param stem: length of the suction stem between the tool tip and the board (keeps the tool above
        the case walls when the board is seated).
    """

    length: float = 0.060
    width: float = 0.040
    thickness: float = 0.0016
    clearance: float = 0.0005
    slide: float = 0.012
    pin_height: float = 0.003
    notch: float = 0.003
    lip_length: float = 0.008
    wall_height: float = 0.014
    lead_in: float = 0.0015
    mass: float = 0.03
    stem: float = 0.018

    def __post_init__(self) -> None:
        _check_clearance("PCBSpec", self.clearance)


def _board_boxes(spec: PCBSpec, rgba: str) -> list[str]:
    """Board with two edge notches (+y edge at x=+15 mm, -y edge at x=-20 mm): five boxes."""
    L, W, t, n = spec.length, spec.width, spec.thickness, spec.notch
    z = spec.stem + t / 2  # EE frame: z down, board below the suction stem
    out = [box("board_core", (L / 2, W / 2 - n, t / 2), (0, 0, z), rgba=rgba, extra='mass="0.02"')]
    for side, xn, tag in ((1.0, 0.015, "p"), (-1.0, -0.020, "n")):
        # EE frame y = -world y at the nominal orientation: the +y (world) edge is at EE y < 0
        y = -side * (W / 2 - n / 2)
        xa0, xa1 = -L / 2, xn - n / 2
        xb0, xb1 = xn + n / 2, L / 2
        out.append(
            box(
                f"board_edge{tag}a",
                ((xa1 - xa0) / 2, n / 2, t / 2),
                ((xa0 + xa1) / 2, y, z),
                rgba=rgba,
                extra='mass="0.0025"',
            )
        )
        out.append(
            box(
                f"board_edge{tag}b",
                ((xb1 - xb0) / 2, n / 2, t / 2),
                ((xb0 + xb1) / 2, y, z),
                rgba=rgba,
                extra='mass="0.0025"',
            )
        )
    return out


def pcb_insertion_scene(spec: PCBSpec = PCBSpec(), contact: ContactParams = STIFF_CONTACT) -> SceneSpec:
    """Mouse-like bottom case with a holder lip and locating pins; a notched board; obstacles.

    Fixture frame (z up): origin = board bottom centre when seated on its four standoffs (z = 0).
    The assembling motion is: descend at ``x = -slide`` between the long walls (clearance 0.5 mm in
    y), slide +x under the holder lip at ``z = pin_height + ~0.3 mm`` (slot clearance 0.5 mm in z),
    and press down so the edge notches go over the two locating pins (0.5 mm clearance) until seated.
    """
    L, W, t, c, s = spec.length, spec.width, spec.thickness, spec.clearance, spec.slide
    wall = 0.004
    floor_z = -0.002
    top = spec.wall_height
    g: list[str] = []
    case_rgba = "0.25 0.28 0.33 1"
    g.append(
        box(
            "case_floor",
            (L / 2 + s / 2 + wall + c, W / 2 + wall + c, 0.002),
            (-s / 2, 0, floor_z - 0.002),
            rgba=case_rgba,
        )
    )
    x0, x1 = -L / 2 - s - 0.002, L / 2 + c / 2  # pocket extent in x (2 mm spare at -x)
    xc, hx = (x0 + x1) / 2, (x1 - x0) / 2
    yin = W / 2 + c / 2
    hz, zc = (top - floor_z) / 2, (top + floor_z) / 2
    li = spec.lead_in
    for sgn, tag in ((1.0, "yp"), (-1.0, "yn")):
        # below the lead-in: full thickness; beside it: only the outer part (the lead-in box fills the
        # triangle, so no sharp inner corner is left above the chamfer face)
        lz0, lz1 = floor_z, top - li
        g.append(
            box(
                f"case_wall_{tag}",
                (hx + wall, wall / 2, (lz1 - lz0) / 2),
                (xc, sgn * (yin + wall / 2), (lz0 + lz1) / 2),
                rgba=case_rgba,
            )
        )
        g.append(
            box(
                f"case_wall_{tag}_top",
                (hx + wall, (wall - li) / 2, li / 2),
                (xc, sgn * (yin + li + (wall - li) / 2), top - li / 2),
                rgba=case_rgba,
            )
        )
    g.append(box("case_wall_xp", (wall / 2, yin, hz), (x1 + wall / 2, 0, zc), rgba=case_rgba))
    g.append(box("case_wall_xn", (wall / 2, yin, hz), (x0 - wall / 2, 0, zc), rgba=case_rgba))
    # lead-in chamfers on the long walls: boxes rotated 45 deg about x
    th = 0.002
    for sgn, tag in ((1.0, "yp"), (-1.0, "yn")):
        # face from (y = sgn*yin, z = top - li) to (y = sgn*(yin + li), z = top); material outwards/down
        u = np.array([sgn, 1.0]) / np.sqrt(2)  # along the face (y, z)
        nvec = np.array([sgn, -1.0]) / np.sqrt(2)  # into the material
        flen = li * np.sqrt(2) + th
        start = np.array([sgn * yin, top - li])
        mid = start + u * flen / 2 + nvec * th / 2
        ang = -sgn * np.pi / 4
        q = (np.cos(ang / 2), np.sin(ang / 2), 0.0, 0.0)
        g.append(
            box(
                f"case_leadin_{tag}",
                (hx, flen / 2, th / 2),
                (xc, mid[0], mid[1]),
                np.array(q),
                rgba="0.3 0.33 0.38 1",
            )
        )
    # standoffs (the seat)
    for i, (sx, sy) in enumerate(((-0.025, -0.014), (-0.025, 0.014), (0.02, -0.014), (0.02, 0.014))):
        g.append(
            box(
                f"case_standoff{i}", (0.002, 0.002, -floor_z / 2), (sx, sy, floor_z / 2), rgba="0.6 0.5 0.2 1"
            )
        )
    # locating pins in the board's edge notches (+y edge at x = +15 mm, -y edge at x = -20 mm)
    n = spec.notch
    hp = spec.pin_height
    for sgn, xn, tag in ((1.0, 0.015, "p"), (-1.0, -0.020, "n")):
        py = sgn * (yin - (n - c / 2) / 2)
        g.append(
            box(
                f"case_pin{tag}",
                ((n - c) / 2, (n - c / 2) / 2, (hp - floor_z) / 2),
                (xn, py, (hp + floor_z) / 2),
                rgba="0.85 0.75 0.3 1",
            )
        )
    # holder lip over the +x end: slot of height thickness + clearance above the pin tops
    lip_bottom = hp + t + c
    lip_top = lip_bottom + 0.003
    lx0 = L / 2 - spec.lip_length
    g.append(
        box(
            "holder_lip",
            ((x1 + wall - lx0) / 2, yin + wall, (lip_top - lip_bottom) / 2),
            ((x1 + wall + lx0) / 2, 0, (lip_top + lip_bottom) / 2),
            rgba="0.2 0.45 0.7 1",
        )
    )
    g.append(
        box(
            "holder_block",
            ((wall) / 2 + 0.002, yin + wall, (lip_top - top) / 2 if lip_top > top else 0.0005),
            (x1 + wall / 2, 0, top + 0.0005),
            rgba="0.2 0.45 0.7 1",
        )
        if lip_top > top
        else ""
    )
    fx, fz = 0.48, -floor_z + 0.004
    worldbody = _TABLE + (
        f'<body name="{FIXTURE_BODY}" pos="{fx} 0 {fz}">\n'
        '<site name="goal_site" pos="0 0 0" size="0.003" group="4"/>\n'
        '<camera name="case_cam" pos="0 -0.25 0.3" xyaxes="1 0 0 0 0.77 0.64" fovy="45"/>\n'
        + "\n".join(x for x in g if x)
        + "\n</body>\n"
        # obstacles near the approach path: the structured-light camera's holder (post + camera)
        f'<body name="camera_holder" pos="{fx - 0.09} 0.19 0">\n'
        '<geom name="obstacle_post" type="box" size="0.015 0.015 0.14" pos="0 0 0.14" '
        'rgba="0.15 0.15 0.15 1"/>\n'
        '<geom name="obstacle_camera" type="box" size="0.02 0.03 0.02" pos="0 -0.01 0.30" '
        'rgba="0.1 0.1 0.12 1"/>\n'
        "</body>\n"
        f'<geom name="obstacle_cable_duct" type="box" size="0.1 0.02 0.03" pos="{fx - 0.02} -0.15 0.03" '
        'rgba="0.3 0.3 0.35 1"/>\n'
    )
    held = "\n".join(_board_boxes(spec, "0.1 0.5 0.2 1")) + (
        f'\n<geom name="board_stem" type="cylinder" size="0.006 {spec.stem / 2}" pos="0 0 {spec.stem / 2}" '
        'mass="0.01" rgba="0.3 0.3 0.3 1"/>'
        f'\n<site name="{PART_SITE}" pos="0 0 {spec.stem + t}" size="0.002" group="4"/>'
    )
    return SceneSpec(
        worldbody_xml=worldbody,
        held_part_xml=held,
        fixture_pos=np.array([fx, 0.0, fz]),
        part_offset=np.array([0.0, 0.0, spec.stem + t]),
        target_prefixes=("case_", "holder_"),
        obstacle_prefixes=("obstacle_", "table"),
        params={
            "clearance": c,
            "slide": s,
            "pin_height": hp,
            "slide_height": hp + 0.35 * c + 0.0001,
            "lip_bottom": lip_bottom,
            "wall_height": top,
            "thickness": t,
        },
        contact=contact,
    )


# --------------------------------------------------------------------------------------------------
# Snap-fit (seed 002 sec. IV)
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SnapFitSpec:
    """Cover, base pocket and spring-loaded latch parameters ([m], [N/m]).

    :param length / width / thickness: cover size.
    :param clearance: cover-to-pocket clearance (total).
    :param latch_overlap: how far each latch tooth reaches over the cover edge when engaged.
    :param latch_stiffness: spring stiffness of each latch's slide joint [N/m].
    :param latch_preload: spring pre-compression at rest [m] (holds the latch on its stop).
    :param latch_travel: latch slide range [m].
    :param handle: height of the cover's handle between the tool tip and the plate.
    """

    length: float = 0.050
    width: float = 0.034
    thickness: float = 0.003
    clearance: float = 0.0006
    wall_height: float = 0.010
    lead_in: float = 0.0015
    latch_overlap: float = 0.0008
    latch_stiffness: float = 1500.0
    latch_preload: float = 0.0005
    latch_travel: float = 0.004
    latch_width: float = 0.012
    mass: float = 0.02
    handle: float = 0.014

    def __post_init__(self) -> None:
        _check_clearance("SnapFitSpec", self.clearance)


def _latch_xml(sgn: float, spec: SnapFitSpec, x_face: float) -> str:
    """A latch on the +x (sgn=1) / -x (sgn=-1) wall: slide joint along the outward normal + spring."""
    tag = "xp" if sgn > 0 else "xn"
    p = spec.latch_overlap + spec.clearance / 2  # tooth protrusion beyond the wall face
    zc = spec.thickness + 0.0001  # catch underside
    ha = 0.0006  # flat catch block height
    hw = spec.latch_width / 2 - 0.0005
    rgba = "0.9 0.5 0.1 1"
    # body frame: origin on the wall face, x outwards (world sgn*x); joint along +x (outwards)
    quat = "1 0 0 0" if sgn > 0 else "0 0 0 1"
    parts = [
        f'<body name="latch_{tag}" pos="{sgn * x_face} 0 0" quat="{quat}">',
        f'<joint name="latch_{tag}" type="slide" axis="1 0 0" range="-0.0001 {spec.latch_travel}" '
        f'stiffness="{spec.latch_stiffness}" springref="{-spec.latch_preload}" damping="3" armature="0.05" '
        'solreflimit="0.004 1" solimplimit="0.95 0.99 0.0005 0.5 2"/>',
        '<inertial pos="0.002 0 0.004" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>',
        box(
            f"latch_{tag}_catch", ((p + 0.003) / 2, hw, ha / 2), ((0.003 - p) / 2, 0, zc + ha / 2), rgba=rgba
        ),
        box(
            f"latch_{tag}_arm",
            (0.0015, hw, (spec.wall_height + 0.004) / 2),
            (0.0035, 0, (spec.wall_height + 0.004) / 2 - 0.002),
            rgba=rgba,
        ),
    ]
    # ramp: 45 deg face from (-p, zc+ha) to (0, zc+ha+p); material outwards (+x) and down
    th = 0.0015
    u = np.array([1.0, 1.0]) / np.sqrt(2)
    nvec = np.array([1.0, -1.0]) / np.sqrt(2)
    flen = p * np.sqrt(2) + th
    start = np.array([-p, zc + ha])
    mid = start + u * flen / 2 + nvec * th / 2
    ang = np.pi / 4  # rotate box z axis onto the face direction (about y): z -> (sin a, cos a)
    q = np.array([np.cos(ang / 2), 0.0, np.sin(ang / 2), 0.0])
    parts.append(box(f"latch_{tag}_ramp", (th / 2, hw, flen / 2), (mid[0], 0, mid[1]), q, rgba=rgba))
    parts.append("</body>")
    return "\n".join(parts)


def snap_fit_scene(spec: SnapFitSpec = SnapFitSpec(), contact: ContactParams = STIFF_CONTACT) -> SceneSpec:
    """Base with a pocket and two spring-loaded latches (slide joints with springs) and a cover.

    Fixture frame (z up): origin = cover bottom centre when seated on the pocket floor. Pressing the
    cover down pushes the latch ramps outwards; once the cover's top passes below the catch, the
    springs snap the latches back over the cover edge (engaged). A camera (``base_cam``) looks down
    on the base for seed 002's circle-detection localisation; a marker disc sits on the base.
    """
    L, W, t, c = spec.length, spec.width, spec.thickness, spec.clearance
    wall = 0.005
    top = spec.wall_height
    xin, yin = L / 2 + c / 2, W / 2 + c / 2
    rgba = "0.85 0.85 0.8 1"
    g = [box("base_floor", (xin + wall, yin + wall, 0.004), (0, 0, -0.004), rgba=rgba)]
    li = spec.lead_in
    lo = top - li  # walls are full thickness below the lead-in, outer part only beside it
    for sgn, tag in ((1.0, "yp"), (-1.0, "yn")):
        g.append(
            box(
                f"base_wall_{tag}",
                (xin + wall, wall / 2, lo / 2),
                (0, sgn * (yin + wall / 2), lo / 2),
                rgba=rgba,
            )
        )
        g.append(
            box(
                f"base_wall_{tag}_top",
                (xin + wall, (wall - li) / 2, li / 2),
                (0, sgn * (yin + li + (wall - li) / 2), top - li / 2),
                rgba=rgba,
            )
        )
    hw = spec.latch_width / 2
    for sgn, tag in ((1.0, "xp"), (-1.0, "xn")):
        # the x walls have a window for the latch in the middle
        seg = (yin - hw) / 2
        for k, yc in enumerate((hw + seg, -hw - seg)):
            g.append(
                box(
                    f"base_wall_{tag}{k}",
                    (wall / 2, seg, lo / 2),
                    (sgn * (xin + wall / 2), yc, lo / 2),
                    rgba=rgba,
                )
            )
            g.append(
                box(
                    f"base_wall_{tag}{k}_top",
                    ((wall - li) / 2, seg, li / 2),
                    (sgn * (xin + li + (wall - li) / 2), yc, top - li / 2),
                    rgba=rgba,
                )
            )
        g.append(
            box(
                f"base_wall_{tag}back",
                (0.0015, hw, top / 2),
                (sgn * (xin + wall + 0.006), 0, top / 2),
                rgba=rgba,
            )
        )
    # lead-in chamfers on all four walls (boxes rotated 45 deg)
    th = 0.002
    for axis, sgn, tag in (("y", 1.0, "yp"), ("y", -1.0, "yn"), ("x", 1.0, "xp"), ("x", -1.0, "xn")):
        inner = yin if axis == "y" else xin
        u = np.array([sgn, 1.0]) / np.sqrt(2)
        nvec = np.array([sgn, -1.0]) / np.sqrt(2)
        flen = li * np.sqrt(2) + th
        mid = np.array([sgn * inner, top - li]) + u * flen / 2 + nvec * th / 2
        if axis == "y":
            ang = -sgn * np.pi / 4
            q = np.array([np.cos(ang / 2), np.sin(ang / 2), 0.0, 0.0])
            g.append(box(f"base_leadin_{tag}", (xin, flen / 2, th / 2), (0, mid[0], mid[1]), q, rgba=rgba))
        else:
            seg = (yin - hw) / 2
            ang = sgn * np.pi / 4
            q = np.array([np.cos(ang / 2), 0.0, np.sin(ang / 2), 0.0])
            for k, yc in enumerate((hw + seg, -hw - seg)):
                g.append(
                    box(f"base_leadin_{tag}{k}", (th / 2, seg, flen / 2), (mid[0], yc, mid[1]), q, rgba=rgba)
                )
    latches = [_latch_xml(1.0, spec, xin), _latch_xml(-1.0, spec, xin)]
    fz = 0.008
    worldbody = _TABLE + (
        f'<body name="{FIXTURE_BODY}" pos="0.5 0 {fz}">\n'
        '<site name="goal_site" pos="0 0 0" size="0.003" group="4"/>\n'
        '<geom name="base_marker" type="cylinder" size="0.006 0.0002" pos="0 0.026 0.0002" '
        'rgba="0.8 0.1 0.1 1" contype="0" conaffinity="0"/>\n'
        '<camera name="base_cam" pos="0 0 0.45" xyaxes="1 0 0 0 1 0" fovy="40"/>\n'
        + "\n".join(g)
        + "\n"
        + "\n".join(latches)
        + "\n</body>\n"
    )
    hh = spec.handle
    held = (
        box(
            "cover_plate",
            (L / 2, W / 2, t / 2),
            (0, 0, hh + t / 2),
            rgba="0.3 0.35 0.85 1",
            extra=f'mass="{spec.mass}"',
        )
        + "\n"
        + box(
            "cover_handle",
            (0.006, 0.006, hh / 2),
            (0, 0, hh / 2),
            rgba="0.3 0.35 0.85 1",
            extra='mass="0.004"',
        )
        + f'\n<site name="{PART_SITE}" pos="0 0 {hh + t}" size="0.002" group="4"/>'
    )
    contact_xml = "\n".join(f'<exclude body1="{FIXTURE_BODY}" body2="latch_{tag}"/>' for tag in ("xp", "xn"))
    return SceneSpec(
        worldbody_xml=worldbody,
        held_part_xml=held,
        contact_xml=contact_xml,
        fixture_pos=np.array([0.5, 0.0, fz]),
        part_offset=np.array([0.0, 0.0, hh + t]),
        target_prefixes=("base_", "latch_"),
        obstacle_prefixes=("table",),
        params={
            "clearance": c,
            "thickness": t,
            "latch_overlap": spec.latch_overlap,
            "latch_stiffness": spec.latch_stiffness,
            "wall_height": top,
            "catch_height": t + 0.0001,
        },
        contact=contact,
    )


# --------------------------------------------------------------------------------------------------
# Robot-free carrier for contact tests
# --------------------------------------------------------------------------------------------------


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
