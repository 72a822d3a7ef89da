"""Exact clearances between boxes and capsules, batched, for the task's margin measurements.

``mujoco.mj_geomDistance`` (mujoco 3.3.7) returned 0 for clearly separated box-box, mesh-box and
mesh-mesh pairs in 5-10 % of random poses here, and the collision pipeline's margin contacts reported
half the gap for some box-box pairs; so the margins are measured with this module instead.

For two separated convex polytopes the closest pair of points is a vertex of one and a point of the
other, or a point on an edge of each; so the distance of two boxes is the smallest of (their corners
to the other solid box, exact by clamping in its frame) and (their 12 x 12 edge pairs, exact segment
distances). A capsule is its segment swept by its radius: the distance of a box and a capsule is the
smallest of (the segment's ends to the solid box) and (the segment to the 12 box edges), minus the
radius. Overlapping boxes get the separating-axis penetration depth (negative). A cylinder (the Panda's
link 7 and its flange, PCB task v2's link clearances) has no such finite candidate set; its distance to a
box is computed by alternating projections onto the two solids (both projections are closed-form; for
disjoint convex sets the iterates converge to a closest pair) and certified by the separating plane
through the last pair: the support functions of box and cylinder give a lower bound, and the value
returned is that lower bound (conservative, within ``tol`` of the true distance once converged).
Everything is batched over pairs; :func:`aabb_gap` (a lower bound) picks the pairs worth computing.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "Boxes",
    "aabb_gap",
    "box_box_distance",
    "box_capsule_distance",
    "box_cylinder_distance",
    "segment_distance",
    "point_box_distance",
]

_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
#: the 12 edges of a box as index pairs into :data:`_CORNERS`
_EDGES = np.array(
    [(i, j) for i in range(8) for j in range(i + 1, 8) if np.abs(_CORNERS[i] - _CORNERS[j]).sum() == 2]
)


class Boxes:
    """Oriented boxes: centres ``c`` (N, 3), rotations ``r`` (N, 3, 3) (columns = box axes in the world),
    half sizes ``h`` (N, 3) [m]."""

    def __init__(self, c: np.ndarray, r: np.ndarray, h: np.ndarray) -> None:
        self.c, self.r, self.h = np.asarray(c, float), np.asarray(r, float), np.asarray(h, float)

    def __len__(self) -> int:
        return self.c.shape[0]

    @property
    def corners(self) -> np.ndarray:
        """(N, 8, 3) world corners."""
        return self.c[:, None, :] + np.einsum("nij,nkj->nki", self.r, _CORNERS[None] * self.h[:, None, :])

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 12, 3) start and end points of the edges."""
        k = self.corners
        return k[:, _EDGES[:, 0]], k[:, _EDGES[:, 1]]


def point_box_distance(p: np.ndarray, boxes: Boxes) -> np.ndarray:
    """Distance of points ``p`` (N, P, 3) to the solid boxes (N) (0 inside): (N, P)."""
    if p.ndim != 3 or p.shape[-1] != 3:
        raise ValueError(f"p must be (N, P, 3), got {p.shape}")
    local = np.einsum("nji,npj->npi", boxes.r, p - boxes.c[:, None, :])
    return np.linalg.norm(np.maximum(np.abs(local) - boxes.h[:, None, :], 0.0), axis=-1)


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance of segments ``p1 q1`` and ``p2 q2`` (broadcast shapes (..., 3)), exact (Ericson,
    *Real-Time Collision Detection*, sec. 5.1.9, with degenerate segments handled)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    f, c, b = (d2 * r).sum(-1), (d1 * r).sum(-1), (d1 * d2).sum(-1)
    eps = 1e-18
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > eps, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        s = np.where(a > eps, s, 0.0)
        t = np.where(e > eps, (b * s + f) / e, 0.0)
        s_lo = np.where(a > eps, np.clip(-c / a, 0.0, 1.0), 0.0)
        s_hi = np.where(a > eps, np.clip((b - c) / a, 0.0, 1.0), 0.0)
    s = np.where(t < 0.0, s_lo, np.where(t > 1.0, s_hi, s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p1 + s[..., None] * d1 - (p2 + t[..., None] * d2), axis=-1)


def _sat_gap(a: Boxes, b: Boxes) -> np.ndarray:
    """Largest separating-axis gap of box pairs (N) (< 0: minus the penetration depth)."""
    axes = [a.r[:, :, i] for i in range(3)] + [b.r[:, :, i] for i in range(3)]
    for i in range(3):
        for j in range(3):
            ax = np.cross(a.r[:, :, i], b.r[:, :, j])
            n = np.linalg.norm(ax, axis=-1, keepdims=True)
            axes.append(np.where(n > 1e-9, ax / np.maximum(n, 1e-12), 0.0))
    ax = np.stack(axes, axis=1)  # (N, 15, 3)
    valid = np.linalg.norm(ax, axis=-1) > 0.5
    pa = (np.abs(np.einsum("nak,nkj->naj", ax, a.r)) * a.h[:, None, :]).sum(-1)
    pb = (np.abs(np.einsum("nak,nkj->naj", ax, b.r)) * b.h[:, None, :]).sum(-1)
    gap = np.abs(np.einsum("nak,nk->na", ax, b.c - a.c)) - pa - pb
    return np.where(valid, gap, -np.inf).max(-1)


def box_box_distance(a: Boxes, b: Boxes) -> np.ndarray:
    """Signed distance [m] of the box pairs ``(a[i], b[i])`` (N) (module docstring)."""
    d_ab = point_box_distance(a.corners, b).min(-1)
    d_ba = point_box_distance(b.corners, a).min(-1)
    pa, qa = a.edges()
    pb, qb = b.edges()
    d_ee = segment_distance(pa[:, :, None], qa[:, :, None], pb[:, None], qb[:, None]).min(axis=(-1, -2))
    d = np.minimum(np.minimum(d_ab, d_ba), d_ee)
    # the 15 separating axes decide overlap for boxes (an edge may cross a face with no corner inside)
    gap = _sat_gap(a, b)
    return np.where(gap <= 0.0, gap, d)


def _segment_hits_box(a: Boxes, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Whether segment ``p[i] q[i]`` (N, 3) meets solid box ``a[i]``: (N,) (slab test in the box frame)."""
    lp = np.einsum("nji,nj->ni", a.r, p - a.c)
    dv = np.einsum("nji,nj->ni", a.r, q - p)
    h = a.h
    inside = np.abs(lp) <= h
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - lp) / dv, (h - lp) / dv
    lo = np.where(dv == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(dv == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return np.maximum(lo.max(-1), 0.0) <= np.minimum(hi.min(-1), 1.0)


def box_capsule_distance(a: Boxes, p: np.ndarray, q: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Signed distance [m] of the pairs of box ``a[i]`` and capsule (segment ``p[i] q[i]`` (N, 3),
    ``radius[i]``): (N,) (module docstring; a segment that meets its box reads ``-radius``)."""
    d_end = point_box_distance(np.stack([p, q], axis=1), a).min(-1)
    pa, qa = a.edges()
    d_edge = segment_distance(pa, qa, p[:, None], q[:, None]).min(-1)
    d = np.where(_segment_hits_box(a, p, q), 0.0, np.minimum(d_end, d_edge))
    return d - np.asarray(radius, float)


def _project_box(a: Boxes, y: np.ndarray) -> np.ndarray:
    """The points of solid boxes ``a`` (N) closest to ``y`` (N, 3)."""
    local = np.einsum("nji,nj->ni", a.r, y - a.c)
    return a.c + np.einsum("nij,nj->ni", a.r, np.clip(local, -a.h, a.h))


def _project_cylinder(c: np.ndarray, axis: np.ndarray, radius: np.ndarray, half: np.ndarray, x: np.ndarray):
    """The points of solid cylinders (centres ``c`` (N, 3), unit axes (N, 3), radii, half lengths (N,))
    closest to ``x`` (N, 3)."""
    v = x - c
    z = (v * axis).sum(-1)
    rad = v - z[:, None] * axis
    n = np.linalg.norm(rad, axis=-1)
    scale = np.where(n > radius, radius / np.maximum(n, 1e-300), 1.0)
    return c + np.clip(z, -half, half)[:, None] * axis + scale[:, None] * rad


def box_cylinder_distance(
    a: Boxes,
    c: np.ndarray,
    axis: np.ndarray,
    radius: np.ndarray,
    half: np.ndarray,
    tol: float = 1e-7,
    max_iter: int = 500,
) -> np.ndarray:
    """Lower bound [m] of the distance of box ``a[i]`` and the solid cylinder (centre ``c[i]`` (N, 3),
    axis ``axis[i]`` (N, 3), ``radius[i]``, half length ``half[i]`` (N,)), within ``tol`` of the
    distance when the alternating projections converge (module docstring); 0 where they touch or
    overlap. (N,)"""
    c = np.asarray(c, float)
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    radius, half = (
        np.broadcast_to(np.asarray(radius, float), c.shape[:1]),
        np.broadcast_to(np.asarray(half, float), c.shape[:1]),
    )
    y = _project_cylinder(c, axis, radius, half, a.c)
    x = _project_box(a, y)
    lower = np.zeros(c.shape[0])
    for _ in range(max_iter):
        y = _project_cylinder(c, axis, radius, half, x)
        x = _project_box(a, y)
        d = x - y
        upper = np.linalg.norm(d, axis=-1)
        n = d / np.maximum(upper, 1e-300)[:, None]  # from the cylinder towards the box
        box_min = (n * a.c).sum(-1) - (np.abs(np.einsum("nk,nkj->nj", n, a.r)) * a.h).sum(-1)
        na = (n * axis).sum(-1)
        cyl_max = (n * c).sum(-1) + half * np.abs(na) + radius * np.sqrt(np.maximum(0.0, 1.0 - na * na))
        lower = np.where(upper > 1e-12, np.maximum(box_min - cyl_max, 0.0), 0.0)
        if np.all(upper - lower <= tol):
            break
    return lower


def aabb_gap(c1: np.ndarray, e1: np.ndarray, c2: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Lower bound of the distance of shapes with axis-aligned boxes (centres ``c``, half extents ``e``,
    broadcast (..., 3)): the distance of the two boxes."""
    return np.linalg.norm(np.maximum(np.abs(c1 - c2) - e1 - e2, 0.0), axis=-1)
