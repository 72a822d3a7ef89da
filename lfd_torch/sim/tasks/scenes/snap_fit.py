"""Snap-fit scene (seed 002 sec. IV): a base pocket with two spring-loaded latches and a cover."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams, box
from lfd_torch.sim.tasks.scenes.common import _TABLE, FIXTURE_BODY, PART_SITE, SceneSpec, _check_clearance

__all__ = ["SnapFitSpec", "snap_fit_scene"]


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
