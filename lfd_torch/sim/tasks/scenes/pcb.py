"""PCB insertion scene (seed 000 sec. 3.1): bottom case, holder lip, locating pins, a notched board."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams, box, fmt
from lfd_torch.sim.tasks.scenes.common import _TABLE, FIXTURE_BODY, PART_SITE, SceneSpec, _check_clearance

__all__ = ["PCBSpec", "PCB_V1", "PIN_NOSES", "pcb_insertion_scene"]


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
    :param pin_nose: ``"flat"``: box pins with square tops against the wall (v0); ``"bullet"``: round
        free-standing pins of diameter ``notch - clearance`` with a hemispherical nose (one capsule each:
        a lead-in as wide as the pin radius, 1.25 mm, on every side), as real locating pins have (v1).
    :param lip_chamfer: width of a 45 degree chamfer on the holder lip's entry (-x) underside edge
        (0: square edge, v0).
    :param slide_margin: height of the board bottom above the pin tops on the slide under the lip;
        None: v0's ``0.35 clearance + 0.1 mm`` (0.275 mm).
    :param slot_over_slide: where the holder slot's clearance is measured from: False (v0) the lip
        underside is ``thickness + clearance`` above the pin tops; True (v1) ``thickness + clearance``
        above the slide path's board bottom (the board passes ``clearance`` under the lip).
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
    pin_nose: str = "flat"
    lip_chamfer: float = 0.0
    slide_margin: float | None = None
    slot_over_slide: bool = False

    def __post_init__(self) -> None:
        _check_clearance("PCBSpec", self.clearance)
        if self.pin_nose not in PIN_NOSES:
            raise ValueError(f"PCBSpec.pin_nose must be one of {PIN_NOSES}, got {self.pin_nose!r}")
        if not 0.0 <= float(self.lip_chamfer) <= 0.0015:
            raise ValueError(
                f"PCBSpec.lip_chamfer must be in [0, 1.5 mm] (the lip is 3 mm), got {self.lip_chamfer!r}"
            )
        if self.slide_margin is not None and not float(self.slide_margin) > 0.0:
            raise ValueError(f"PCBSpec.slide_margin must be > 0 [m] or None, got {self.slide_margin!r}")

    @property
    def slide_height(self) -> float:
        """Board-bottom height of the slide under the lip, fixture frame [m]."""
        if self.slide_margin is None:
            return self.pin_height + 0.35 * self.clearance + 0.0001
        return self.pin_height + self.slide_margin

    @property
    def lip_bottom(self) -> float:
        """Height of the holder lip's underside, fixture frame [m]."""
        base = self.slide_height if self.slot_over_slide else self.pin_height
        return base + self.thickness + self.clearance


#: the pin shapes of :class:`PCBSpec` (``pin_nose``)
PIN_NOSES = ("flat", "bullet")
#: PCB task v1 (``lfd_torch/PCBInsertion-v1``, frozen): bullet-nosed pins, a 1 mm lip chamfer, the board
#: 0.5 mm above the pin tops and 0.5 mm below the lip on its slide; clearances as v0 (0.5 mm).


PCB_V1 = PCBSpec(pin_nose="bullet", lip_chamfer=0.001, slide_margin=0.0005, slot_over_slide=True)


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
        if spec.pin_nose == "flat":
            py = sgn * (yin - (n - c / 2) / 2)
            g.append(
                box(
                    f"case_pin{tag}",
                    ((n - c) / 2, (n - c / 2) / 2, (hp - floor_z) / 2),
                    (xn, py, (hp + floor_z) / 2),
                    rgba="0.85 0.75 0.3 1",
                )
            )
        else:
            # round pin, c / 2 from the notch sides and c from the notch bottom (board centred); the
            # capsule's top hemisphere is the bullet nose (top at pin_height), the bottom one in the floor
            r = (n - c) / 2
            py = sgn * (W / 2 - n + c + r)
            g.append(
                f'<geom name="case_pin{tag}" type="capsule" size="{fmt(r)}" '
                f'fromto="{fmt(xn, py, floor_z)} {fmt(xn, py, hp - r)}" rgba="0.85 0.75 0.3 1"/>'
            )
    # holder lip over the +x end: slot of height thickness + clearance (PCBSpec.lip_bottom)
    lip_bottom = spec.lip_bottom
    lip_top = lip_bottom + 0.003
    lx0 = L / 2 - spec.lip_length
    ch = float(spec.lip_chamfer)
    lip_rgba = "0.2 0.45 0.7 1"
    g.append(
        box(
            "holder_lip",
            ((x1 + wall - lx0 - ch) / 2, yin + wall, (lip_top - lip_bottom) / 2),
            ((x1 + wall + lx0 + ch) / 2, 0, (lip_top + lip_bottom) / 2),
            rgba=lip_rgba,
        )
    )
    if ch > 0:
        # entry chamfer: the block above it and a square rod rotated 45 deg about y whose lower-left face
        # runs from (lx0, lip_bottom + ch) to (lx0 + ch, lip_bottom); the rest of the rod is inside the lip
        g.append(
            box(
                "holder_lip_entry",
                (ch / 2, yin + wall, (lip_top - lip_bottom - ch) / 2),
                (lx0 + ch / 2, 0, (lip_top + lip_bottom + ch) / 2),
                rgba=lip_rgba,
            )
        )
        a = np.pi / 4
        g.append(
            box(
                "holder_lip_chamfer",
                (ch / np.sqrt(2), yin + wall, ch / np.sqrt(2)),
                (lx0 + ch, 0, lip_bottom + ch),
                np.array([np.cos(a / 2), 0.0, np.sin(a / 2), 0.0]),
                rgba=lip_rgba,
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
            "slide_height": spec.slide_height,
            "lip_bottom": lip_bottom,
            "wall_height": top,
            "thickness": t,
        },
        contact=contact,
    )
