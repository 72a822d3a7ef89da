"""Contact parameters and MJCF primitives for contact-realistic assembly scenes.

MuJoCo's default soft contacts (``solref = (0.02, 1)``, ``solimp = (0.9, 0.95, 0.001)``, pyramidal
cone) let a peg slide through a 0.1 mm clearance hole and let light latches be pushed through. The
values here were measured on this machine (see :mod:`lfd_torch.sim.tasks.realism`) to make
offsets beyond the clearance fail and tilted parts jam near the geometric limit:

* ``solref = (0.004, 1)``: 4 ms time constant, critically damped (stiff, but still > 2 physics steps);
* ``solimp = (0.95, 0.99, 0.0005, 0.5, 2)``: impedance rises to 0.99 within 0.5 mm penetration;
* elliptic friction cone with ``impratio = 10`` (less slip in sticking contacts, needed for jamming);
* ``margin = 0``; physics time step 1 ms with the ``implicitfast`` integrator.

Parts are built from primitives only (boxes, cylinders, rings of boxes): MuJoCo turns meshes into
their convex hulls, which would close every hole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_mul

__all__ = [
    "ContactParams",
    "DEFAULT_CONTACT",
    "STIFF_CONTACT",
    "mjcf_header",
    "box",
    "cylinder",
    "ring_of_boxes",
    "chamfer_ring",
    "rect_frame",
    "fmt",
]


@dataclass(frozen=True)
class ContactParams:
    """Global contact and solver settings written into a scene's ``<option>`` / ``<default>``.

    :param solref: (time constant [s], damping ratio) of the contact constraint.
    :param solimp: (d0, d_width, width [m], midpoint, power) impedance of the contact constraint.
    :param cone: friction cone ("elliptic" or "pyramidal").
    :param impratio: ratio of frictional to normal constraint impedance (elliptic cones only).
    :param margin: contact margin [m].
    :param timestep: physics time step [s].
    :param integrator: MuJoCo integrator name.
    :param friction: default (sliding, torsional, rolling) friction.
    :param noslip_iterations: MuJoCo noslip solver iterations (0 = off).
    """

    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.0005, 0.5, 2.0)
    cone: str = "elliptic"
    impratio: float = 10.0
    margin: float = 0.0
    timestep: float = 0.001
    integrator: str = "implicitfast"
    friction: tuple[float, float, float] = (0.3, 0.005, 0.0001)
    noslip_iterations: int = 0


#: The stiff contact parameters every task uses by default.
STIFF_CONTACT = ContactParams()
#: MuJoCo's own defaults (soft contacts), kept for the contact-realism comparison tests.
DEFAULT_CONTACT = ContactParams(
    solref=(0.02, 1.0),
    solimp=(0.9, 0.95, 0.001, 0.5, 2.0),
    cone="pyramidal",
    impratio=1.0,
    friction=(1.0, 0.005, 0.0001),
)


def fmt(*values: float) -> str:
    """Format numbers for MJCF attributes (enough digits for 1 um geometry)."""
    return " ".join(f"{float(v):.9g}" for v in values)


def mjcf_header(params: ContactParams = STIFF_CONTACT, *, gravity: float = -9.81) -> str:
    """``<option>`` + ``<default>`` + ``<size>`` block for a scene with the given contact parameters."""
    return (
        f'<option timestep="{params.timestep}" integrator="{params.integrator}" cone="{params.cone}" '
        f'impratio="{params.impratio}" noslip_iterations="{params.noslip_iterations}" '
        f'gravity="0 0 {gravity}"/>\n'
        f'<default><geom solref="{fmt(*params.solref)}" solimp="{fmt(*params.solimp)}" '
        f'margin="{params.margin}" friction="{fmt(*params.friction)}"/></default>\n'
    )


_Z_AXIS = np.array([0.0, 0.0, 1.0])


def box(
    name: str | None,
    half: tuple[float, float, float] | np.ndarray,
    pos: tuple[float, float, float] | np.ndarray,
    quat: np.ndarray | None = None,
    *,
    rgba: str = "0.6 0.6 0.65 1",
    extra: str = "",
) -> str:
    """One box geom (half sizes ``half``) at ``pos`` with orientation ``quat`` (w, x, y, z)."""
    n = f'name="{name}" ' if name else ""
    q = f' quat="{fmt(*quat)}"' if quat is not None else ""
    return f'<geom {n}type="box" size="{fmt(*half)}" pos="{fmt(*pos)}"{q} rgba="{rgba}" {extra}/>'


def cylinder(
    name: str | None,
    radius: float,
    half_length: float,
    pos: tuple[float, float, float] | np.ndarray,
    *,
    rgba: str = "0.7 0.7 0.75 1",
    extra: str = "",
) -> str:
    """One cylinder geom (axis along the local z axis)."""
    n = f'name="{name}" ' if name else ""
    return (
        f'<geom {n}type="cylinder" size="{fmt(radius, half_length)}" pos="{fmt(*pos)}" '
        f'rgba="{rgba}" {extra}/>'
    )


def ring_of_boxes(
    prefix: str,
    inner_radius: float,
    wall: float,
    z_bottom: float,
    z_top: float,
    n_segments: int = 32,
    *,
    center: tuple[float, float] = (0.0, 0.0),
    rgba: str = "0.55 0.55 0.6 1",
    extra: str = "",
) -> list[str]:
    """A round hole approximated by ``n_segments`` boxes whose inner faces form a regular polygon.

    The polygon's inscribed circle has radius ``inner_radius``: a cylinder of radius ``r`` centred in
    it has the same radial gap ``inner_radius - r`` to every face (the corners lie further out), so the
    diametral clearance is ``2 (inner_radius - r)`` exactly along every face normal.

    :returns: list of ``<geom>`` strings named ``{prefix}{i}``.
    """
    half_z = (z_top - z_bottom) / 2
    zc = (z_top + z_bottom) / 2
    # Tangential half length: covers the polygon side at the outer face (overlap between neighbours
    # lies outside the hole and is harmless for static geoms).
    half_t = (inner_radius + wall) * np.tan(np.pi / n_segments) * 1.02
    geoms = []
    for i in range(n_segments):
        a = 2 * np.pi * i / n_segments
        c = inner_radius + wall / 2
        pos = (center[0] + c * np.cos(a), center[1] + c * np.sin(a), zc)
        geoms.append(
            box(
                f"{prefix}{i}",
                (wall / 2, half_t, half_z),
                pos,
                axis_angle_to_quat(_Z_AXIS, a),
                rgba=rgba,
                extra=extra,
            )
        )
    return geoms


def chamfer_ring(
    prefix: str,
    inner_radius: float,
    chamfer: float,
    z_top: float,
    n_segments: int = 32,
    *,
    thickness: float = 0.002,
    center: tuple[float, float] = (0.0, 0.0),
    rgba: str = "0.5 0.5 0.55 1",
    extra: str = "",
) -> list[str]:
    """A 45 degree lead-in chamfer of width ``chamfer`` on top of a ring-of-boxes hole.

    Each segment is a box rotated 45 degrees about its tangential axis. Its inclined inner face runs
    from radius ``inner_radius`` at height ``z_top`` (the top of the cylindrical bore) to radius
    ``inner_radius + chamfer`` at ``z_top + chamfer``; the box lies behind the face (``thickness``),
    its lower back edge buried in the bore wall (its upper back edge leaves a small lip
    ``thickness / sqrt(2)`` above ``z_top + chamfer``, outside the chamfer).
    """
    half_t = (inner_radius + chamfer + thickness) * np.tan(np.pi / n_segments) * 1.05
    s = chamfer * np.sqrt(2.0)  # face length
    half_n = thickness / 2
    n_r, n_z = np.sqrt(0.5), -np.sqrt(0.5)  # from the face into the material: outwards and down
    q_tilt = np.array([np.cos(np.pi / 8), 0.0, np.sin(np.pi / 8), 0.0])  # +45 deg about y
    geoms = []
    for i in range(n_segments):
        a = 2 * np.pi * i / n_segments
        # the face starts exactly at the bore's top edge
        r_mid = inner_radius + s / 2 * np.sqrt(0.5)
        z_mid = z_top + s / 2 * np.sqrt(0.5)
        cr, cz = r_mid + n_r * half_n, z_mid + n_z * half_n
        q = quat_mul(axis_angle_to_quat(_Z_AXIS, a), q_tilt)
        pos = (center[0] + cr * np.cos(a), center[1] + cr * np.sin(a), cz)
        geoms.append(box(f"{prefix}{i}", (half_n, half_t, s / 2), pos, q, rgba=rgba, extra=extra))
    return geoms


def rect_frame(
    prefix: str,
    inner_half: tuple[float, float],
    wall: float,
    z_bottom: float,
    z_top: float,
    *,
    center: tuple[float, float] = (0.0, 0.0),
    rgba: str = "0.5 0.55 0.6 1",
    extra: str = "",
) -> list[str]:
    """Four boxes forming a rectangular opening of half sizes ``inner_half`` (x, y) in the xy plane."""
    hx, hy = inner_half
    hz = (z_top - z_bottom) / 2
    zc = (z_top + z_bottom) / 2
    cx, cy = center
    return [
        box(f"{prefix}xp", (wall / 2, hy + wall, hz), (cx + hx + wall / 2, cy, zc), rgba=rgba, extra=extra),
        box(f"{prefix}xn", (wall / 2, hy + wall, hz), (cx - hx - wall / 2, cy, zc), rgba=rgba, extra=extra),
        box(f"{prefix}yp", (hx, wall / 2, hz), (cx, cy + hy + wall / 2, zc), rgba=rgba, extra=extra),
        box(f"{prefix}yn", (hx, wall / 2, hz), (cx, cy - hy - wall / 2, zc), rgba=rgba, extra=extra),
    ]
