"""Scene of the insert-and-rotate task (seed 001 sec. III-A, Fig. 7): a lug on a shaft, an L-shaped
bayonet slot in a receptacle on a platform. Primitives only (boxes, a cylinder), stiff contacts.

Geometry (fixture frame, z up, origin = the goal of the part site = the shaft's tip centre when the
part is inserted and rotated to lock; ``c`` the clearance *per direction*, seed 001: 2 mm)::

    side view (slot unrolled)              top view
                 lead-ins (45 deg, ch)         axial slot at angle -theta_lock
     z_top ___   ___________                  \\  (lug width w + 2 c)
           |  | |           |   upper band       \\__
           |  | |___________|   (locks the lug)  (  )  bore radius R_b = r_shaft + c
     h + c |  |______________   lower band:       ``-- circumferential slot, -theta .. 0
        -c |________________|   circumferential   lug at 0 = locked (fixture +x)
           floor                slot (h + 2 c high)

* the held part: a shaft of radius ``shaft_radius`` along the tool axis with one lug (a box of width
  ``w``, height ``h``, reaching ``lug_reach`` from the axis) at its tip; the part site is the tip centre;
* the receptacle: a floor, a lower band (``z`` in ``[-c, h + c]``) with the circumferential slot
  (radially ``[R_b, R_s]``, ``R_s = lug_reach + c``; angularly from the axial slot to the lock stop),
  an upper band (``[h + c, z_top]``) with the bore and the axial slot (the vertical leg of the L),
  45 deg lead-ins of width ``chamfer`` on the bore and slot edges, an outer wall (the slots' back);
* the receptacle stands on a platform (its top outside the receptacle is an obstacle), on the table.

Rings are polygons of boxes (inscribed radius exact, see :func:`~lfd_torch.sim.tasks.contact.ring_of_boxes`);
the slot's side faces are explicit boxes ("cheeks") whose faces lie exactly ``w / 2 + c`` from the
slot's centre plane, so the 2 mm per direction is exact at the lug's faces.

Geom name groups (the env's phase table, :mod:`lfd_torch.sim.tasks.insert_rotate`, refers to them):
``bay_lead*`` (lead-ins), ``bay_up*`` (upper band and its cheeks), ``bay_lo*`` (lower band, cheeks,
stop), ``bay_back*`` (outer wall: back of both slots), ``bay_floor``; obstacles ``platform``, ``table``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_mul
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams, box, cylinder
from lfd_torch.sim.tasks.scenes.common import _TABLE, FIXTURE_BODY, PART_SITE, SceneSpec, _check_clearance

__all__ = ["BayonetSpec", "insert_rotate_scene", "GEOM_GROUPS"]

_Z = np.array([0.0, 0.0, 1.0])

#: geom-name prefix of each contact group of the receptacle (see the module docstring)
GEOM_GROUPS: dict[str, str] = {
    "lead_in": "bay_lead",
    "upper": "bay_up",
    "lower": "bay_lo",
    "back": "bay_back",
    "floor": "bay_floor",
}


@dataclass(frozen=True)
class BayonetSpec:
    """Sizes of the lug, the L-shaped slot and the platform [m], [deg].

    :param clearance: gap per direction between the part and the slot / bore (seed 001: 2 mm).
    :param shaft_radius: shaft radius. :param shaft_length: tool tip -> shaft tip.
    :param lug_width / lug_height: lug size across / along the shaft axis.
    :param lug_reach: radial distance of the lug's outer face from the axis.
    :param lock_deg: rotation from the axial slot to the lock stop (about the fixture z axis).
    :param upper_height: thickness of the upper band (the axial slot's length above the lower band).
    :param chamfer: 45 deg lead-in width on the bore and slot entry edges.
    :param back_wall: thickness of the outer (back) wall. :param n_segments: polygon segments per ring.
    :param platform_height / platform_half: the platform under the receptacle.
    :param friction: sliding friction part / receptacle. :param density: part density [kg/m^3].
    """

    clearance: float = 0.002
    shaft_radius: float = 0.010
    shaft_length: float = 0.070
    lug_width: float = 0.006
    lug_height: float = 0.006
    lug_reach: float = 0.020
    lock_deg: float = 30.0
    upper_height: float = 0.015
    chamfer: float = 0.002
    back_wall: float = 0.008
    n_segments: int = 48
    platform_height: float = 0.060
    platform_half: float = 0.080
    friction: float = 0.3
    density: float = 2700.0

    def __post_init__(self) -> None:
        _check_clearance("BayonetSpec", self.clearance)
        if not 0.0 < self.lock_deg < 90.0:
            raise ValueError(f"BayonetSpec.lock_deg must lie in (0, 90) deg, got {self.lock_deg!r}")
        if not self.lug_reach > self.shaft_radius + self.clearance:
            raise ValueError("BayonetSpec.lug_reach must exceed shaft_radius + clearance")

    # derived sizes
    @property
    def bore_radius(self) -> float:
        """``R_b = r_shaft + c``."""
        return self.shaft_radius + self.clearance

    @property
    def slot_radius(self) -> float:
        """``R_s = lug_reach + c`` (the slots' back wall)."""
        return self.lug_reach + self.clearance

    @property
    def z_ceiling(self) -> float:
        """Top of the lower band = underside of the upper band, ``h + c``."""
        return self.lug_height + self.clearance

    @property
    def z_top(self) -> float:
        """Top face of the receptacle (below the lead-ins' upper edge by nothing: they are cut in)."""
        return self.z_ceiling + self.upper_height

    @property
    def half_slot(self) -> float:
        """Half width of the slots across the lug, ``w / 2 + c``."""
        return self.lug_width / 2 + self.clearance


def _ring(prefix: str, r_in: float, wall: float, z0: float, z1: float, n: int, keep) -> list[str]:
    """Polygon ring of ``n`` boxes (inscribed radius ``r_in``), only the segments ``keep(a0, a1)``."""
    half_t = (r_in + wall) * math.tan(math.pi / n) * 1.02
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        if not keep(a - math.pi / n, a + math.pi / n):
            continue
        c = r_in + wall / 2
        out.append(
            box(
                f"{prefix}{i}",
                (wall / 2, half_t, (z1 - z0) / 2),
                (c * math.cos(a), c * math.sin(a), (z0 + z1) / 2),
                axis_angle_to_quat(_Z, a),
                rgba="0.55 0.57 0.62 1",
            )
        )
    return out


def _in_frame(angle: float, x: float, y: float) -> tuple[float, float]:
    ca, sa = math.cos(angle), math.sin(angle)
    return ca * x - sa * y, sa * x + ca * y


def _cheek(name: str, angle: float, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> str:
    """Box spanning ``[x0, x1] x [y0, y1] x [z0, z1]`` in the frame rotated by ``angle`` about z."""
    cx, cy = _in_frame(angle, (x0 + x1) / 2, (y0 + y1) / 2)
    return box(
        name,
        ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2),
        (cx, cy, (z0 + z1) / 2),
        axis_angle_to_quat(_Z, angle),
        rgba="0.5 0.52 0.58 1",
    )


def _angle_in(a: float, lo: float, hi: float) -> bool:
    """Whether angle ``a`` (any branch) lies in ``[lo, hi]`` (``hi - lo < 2 pi``)."""
    d = (a - lo) % (2 * math.pi)
    return d <= hi - lo


def _span_hits(a0: float, a1: float, lo: float, hi: float) -> bool:
    """Whether the angular span ``[a0, a1]`` intersects ``[lo, hi]``."""
    return _angle_in(a0, lo, hi) or _angle_in(a1, lo, hi) or _angle_in(lo, a0, a1)


def insert_rotate_scene(
    spec: BayonetSpec = BayonetSpec(), contact: ContactParams = STIFF_CONTACT
) -> SceneSpec:
    """The receptacle on its platform and the lugged shaft (module docstring)."""
    s = spec
    c, rb, rs, n = s.clearance, s.bore_radius, s.slot_radius, s.n_segments
    th = math.radians(s.lock_deg)
    hs = s.half_slot
    zc, zt, ch = s.z_ceiling, s.z_top, s.chamfer
    # angular half width of the axial slot strip at the bore radius (generous: cheeks close the rest)
    da = math.asin(min(1.0, hs / rb))
    axial = (-th - da, -th + da)
    swept = (-th - da, da)
    g: list[str] = []
    ro = rs + s.back_wall
    g.append(box("bay_floor", (ro, ro, 0.003), (0, 0, -c - 0.003), rgba="0.45 0.47 0.52 1"))
    # lower band: inner ring outside the swept range, cheeks at the slot's start and the lock stop
    g += _ring("bay_lo_ring", rb, rs - rb, -c, zc, n, lambda a0, a1: not _span_hits(a0, a1, *swept))
    e = 0.007  # cheek thickness (reaches under the nearest kept ring segment)
    g.append(_cheek("bay_lo_start", -th, rb - 0.001, rs, -hs - e, -hs, -c, zc))
    g.append(_cheek("bay_lo_stop", 0.0, rb - 0.001, rs, hs, hs + e, -c, zc))
    # upper band: inner ring without the axial strip, its two cheeks
    # (below the lead-ins: the bore's and the cheeks' top edges are cut back by ``chamfer``)
    not_axial = lambda a0, a1: not _span_hits(a0, a1, *axial)  # noqa: E731
    g += _ring("bay_up_ring", rb, rs - rb, zc, zt - ch, n, not_axial)
    g += _ring("bay_up_cap", rb + ch, rs - rb - ch, zt - ch, zt, n, not_axial)
    for sgn, tag in ((-1.0, "n"), (1.0, "p")):
        y0, y1 = sorted((sgn * hs, sgn * (hs + e)))
        g.append(_cheek(f"bay_up_cheek_{tag}", -th, rb - 0.001, rs, y0, y1, zc, zt - ch))
        y0, y1 = sorted((sgn * (hs + ch), sgn * (hs + e)))
        g.append(_cheek(f"bay_up_cheek_cap_{tag}", -th, rb - 0.001, rs, y0, y1, zt - ch, zt))
    # outer wall (the back of both slots), full height
    g += _ring("bay_back", rs, s.back_wall, -c, zt, n, lambda a0, a1: True)
    # lead-ins: 45 deg boxes on the bore's top edge (outside the slot) and on the cheeks' top edges
    t = 0.002  # lead-in box thickness behind its face
    flen = ch * math.sqrt(2.0)
    q_tilt = np.array([math.cos(math.pi / 8), 0.0, math.sin(math.pi / 8), 0.0])  # +45 deg about y
    half_t = (rb + ch + t) * math.tan(math.pi / n) * 1.05
    for i in range(n):
        a = 2 * math.pi * i / n
        if _span_hits(a - math.pi / n, a + math.pi / n, *axial):
            continue
        r_mid = rb + flen / 2 * math.sqrt(0.5) + math.sqrt(0.5) * t / 2
        z_mid = zt - ch + flen / 2 * math.sqrt(0.5) - math.sqrt(0.5) * t / 2
        q = quat_mul(axis_angle_to_quat(_Z, a), q_tilt)
        g.append(
            box(
                f"bay_lead_bore{i}",
                (t / 2, half_t, flen / 2),
                (r_mid * math.cos(a), r_mid * math.sin(a), z_mid),
                q,
                rgba="0.6 0.62 0.66 1",
            )
        )
    # the cheeks' lead-ins: the face runs from (y = +-hs, z_top - ch) to (y = +-(hs + ch), z_top)
    for sgn, tag in ((1.0, "p"), (-1.0, "n")):
        y_mid = sgn * (hs + ch / 2 + math.sqrt(0.5) * t / 2)
        z_mid = zt - ch / 2 - math.sqrt(0.5) * t / 2
        cx, cy = _in_frame(-th, (rb + rs) / 2, y_mid)
        q_face = axis_angle_to_quat(np.array([1.0, 0.0, 0.0]), sgn * math.pi / 4)
        q = quat_mul(axis_angle_to_quat(_Z, -th), q_face)
        g.append(
            box(
                f"bay_lead_cheek_{tag}",
                ((rs - rb) / 2, flen / 2, t / 2),
                (cx, cy, z_mid),
                q,
                rgba="0.6 0.62 0.66 1",
            )
        )
    fz = s.platform_height + 0.006 + c  # fixture origin above the table: platform + floor + clearance
    worldbody = _TABLE + (
        f'<geom name="platform" type="box" '
        f'size="{s.platform_half} {s.platform_half} {s.platform_height / 2}" '
        f'pos="0.5 0 {s.platform_height / 2}" rgba="0.35 0.4 0.5 1"/>\n'
        f'<body name="{FIXTURE_BODY}" pos="0.5 0 {fz}">\n'
        '<site name="goal_site" pos="0 0 0" size="0.003" group="4"/>\n' + "\n".join(g) + "\n</body>\n"
    )
    fr = f'friction="{s.friction} 0.005 0.0001"'
    r_mass = math.pi * s.shaft_radius**2 * s.shaft_length * s.density
    lx0 = s.shaft_radius - 0.002
    l_mass = (s.lug_reach - lx0) * s.lug_width * s.lug_height * s.density
    ls = s.shaft_length
    held = (
        cylinder(
            "part_shaft",
            s.shaft_radius,
            ls / 2,
            (0, 0, ls / 2),
            extra=f'mass="{r_mass:.6g}" {fr}',
            rgba="0.8 0.7 0.3 1",
        )  # fmt: skip
        + "\n"
        + box(
            "part_lug",
            ((s.lug_reach - lx0) / 2, s.lug_width / 2, s.lug_height / 2),
            ((s.lug_reach + lx0) / 2, 0.0, ls - s.lug_height / 2),
            rgba="0.85 0.45 0.2 1",
            extra=f'mass="{l_mass:.6g}" {fr}',
        )
        + f'\n<site name="{PART_SITE}" pos="0 0 {ls}" size="0.002" group="4"/>'
    )
    return SceneSpec(
        worldbody_xml=worldbody,
        held_part_xml=held,
        fixture_pos=np.array([0.5, 0.0, fz]),
        part_offset=np.array([0.0, 0.0, ls]),
        target_prefixes=("bay_",),
        obstacle_prefixes=("table", "platform"),
        params={
            "clearance": c,
            "bore_radius": rb,
            "slot_radius": rs,
            "half_slot": hs,
            "z_ceiling": zc,
            "z_top": zt,
            "chamfer": ch,
            "lock_deg": s.lock_deg,
            "mass": r_mass + l_mass,
        },
        contact=contact,
    )
