"""Contact-realism probes: push a held peg into its hole with a robot-free impedance carrier.

Used by the tests and to document the contact parameters (:mod:`lfd_torch.sim.tasks.contact`). The
peg is held by :class:`~lfd_torch.sim.tasks.drivers.FloatingDriver` (1.5 kg / 0.02 kg m^2 carrier,
Cartesian impedance), laterally at its start position, pushed down with a constant force (the
z target follows the peg ``force / K`` below it), orientation held with ``k_ori``.

Measured on this machine (15 mm steel peg, 35 mm bore, 1 mm chamfer, 20 N push, ``k_ori`` 2000
Nm/rad for the held tilt), stiff contacts ``solref (0.004, 1)``; geometric jam depth of the tip
centre ``(D - d cos a) / tan a - (d / 2) sin a``:

======================  =========  ======  ======  ======
diametral clearance     nominal    1 deg   2 deg   3 deg
======================  =========  ======  ======  ======
0.5 mm (geom. limit)    35.0 mm    28.6    14.3    9.5
0.5 mm (simulated)      inserted   30.7    15.0    10.2
0.2 mm (geom. limit)               11.5    5.7     3.8
0.2 mm (simulated)      inserted   12.4    6.4     4.5
0.1 mm (geom. limit)               5.7     2.9     1.9
0.1 mm (simulated)      inserted   6.5-6.8 3.6     2.4
0.05 mm (geom. limit)              2.9     1.4     1.0
0.05 mm (simulated)     inserted   3.8     2.1     1.5
======================  =========  ======  ======  ======

The simulated jam lies 0.5-1 mm deeper than the rigid-body limit at every clearance: the contacts
interpenetrate ~10-20 um laterally under the wedging forces (0.15 mm at the floor under 20 N). That
error is 15-25 % of the jam depth at 0.1-0.2 mm clearance and 35-60 % at 0.05 mm, so **0.1 mm
diametral clearance is the tightest this contact model simulates faithfully** (the default of the
peg task; seed 003's real parts had 0.02-0.03 mm). A lateral offset beyond clearance + chamfer
leaves the peg on the rim with both the stiff and the default contacts; with MuJoCo's default
(soft) contacts penetration under load is far larger.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from lfd_torch.sim.controllers.cartesian_impedance import ImpedanceGains
from lfd_torch.sim.tasks.base import EE_DOWN, quat_from_axis_angle, quat_mul, quat_to_mat
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.drivers import FloatingDriver
from lfd_torch.sim.tasks.scenes import PART_SITE, PEG_STEEL_15, PegSpec, peg_in_hole_scene

__all__ = ["geometric_jam_depth", "push_peg", "fixed_force_baseline"]


def geometric_jam_depth(radius: float, clearance: float, tilt_deg: float) -> float:
    """Rigid-body depth [m] of the tip centre of a peg held at ``tilt_deg`` when it wedges.

    Two-point contact of a cylinder (diameter ``d``) in a bore (``D = d + clearance``): the part of
    the peg inside the bore spans ``d cos a + l tan a`` horizontally, which reaches ``D`` at
    ``l = (D - d cos a) / tan a`` below the bore top (``l`` = depth of the lowest rim point); the tip
    centre is ``(d / 2) sin a`` higher.
    """
    a = np.radians(tilt_deg)
    if a <= 0:
        return float("inf")
    d = 2 * radius
    return float((d + clearance - d * np.cos(a)) / np.tan(a) - radius * np.sin(a))


def push_peg(
    clearance: float = 1e-4,
    *,
    tilt_deg: float = 0.0,
    offset: float = 0.0,
    force: float = 20.0,
    duration: float = 2.0,
    contact: ContactParams = STIFF_CONTACT,
    k_pos: float = 3000.0,
    k_ori: float | None = None,
    peg: PegSpec = PEG_STEEL_15,
    start_height: float = 0.003,
) -> dict[str, float]:
    """Push a peg (tip ``start_height`` above the bore top, lateral ``offset`` along x, tilted
    ``tilt_deg`` about y) down with ``force`` for ``duration`` seconds.

    :returns: ``depth`` (tip centre below the bore top [m], negative = above), ``max_penetration``
        (deepest contact interpenetration seen [m]), ``lateral`` (final lateral tip offset [m]),
        ``unstable`` (1.0 when the state went non-finite).
    """
    spec = peg_in_hole_scene(replace(peg, clearance=float(clearance)), contact)
    drv = FloatingDriver(spec)
    m, d = drv.model, drv.data
    q = quat_mul(quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(tilt_deg)), EE_DOWN)
    r = quat_to_mat(q)
    top = spec.fixture_pos
    pos = top + np.array([offset, 0.0, start_height]) - r @ spec.part_offset
    drv.reset(pos, q)
    drv.set_gains(ImpedanceGains(k_pos, np.sqrt(k_pos) if k_ori is None else k_ori, 100.0, 10.0))
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, PART_SITE)
    max_pen = 0.0
    for _ in range(int(round(duration / m.opt.timestep)) // 10):
        pz = d.site_xpos[drv.ee_site][2]
        drv.set_target(np.array([pos[0], pos[1], pz - force / k_pos]), q, np.zeros(6))
        drv.step(10)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return {
                "depth": float("nan"),
                "max_penetration": float("nan"),
                "lateral": float("nan"),
                "unstable": 1.0,
            }
        if d.ncon:
            max_pen = max(max_pen, float(-min(c.dist for c in d.contact[: d.ncon])))
    tip = d.site_xpos[site]
    return {
        "depth": float(top[2] - tip[2]),
        "max_penetration": max_pen,
        "lateral": float(np.hypot(tip[0] - top[0], tip[1] - top[1])),
        "unstable": 0.0,
    }


def fixed_force_baseline(
    angles_deg: list[float] | np.ndarray,
    trials: int = 5,
    seed: int = 0,
    *,
    force: tuple[float, float, float, float, float] = (0.0, 0.0, 25.0, 0.0, 0.0),
    max_episode_time: float = 15.0,
    peg: str | PegSpec = "steel15",
) -> dict[float, dict[str, float]]:
    """Seed 003's "pure impedance control" baseline: a constant desired force through the admittance
    controller, from initial angular errors ``angles_deg`` (random tilt axis, lateral error within
    +-0.1 mm), ``trials`` episodes each.

    :returns: per angle ``{"success_rate", "mean_depth" [m], "mean_time" [s]}``.
    """
    from lfd_torch.sim.tasks.peg_in_hole import PegInHoleEnv

    env = PegInHoleEnv(peg, max_episode_time=max_episode_time)
    rng = np.random.default_rng(seed)
    out: dict[float, dict[str, float]] = {}
    a = np.asarray(force, dtype=np.float64)
    for ang in angles_deg:
        succ, depth, times = [], [], []
        for _ in range(trials):
            r = 1e-4 * np.sqrt(rng.uniform())
            phi = rng.uniform(0, 2 * np.pi)
            err = {
                "lateral": (r * np.cos(phi), r * np.sin(phi)),
                "angle_deg": float(ang),
                "axis_deg": float(rng.uniform(0, 360)),
            }
            env.reset(seed=int(rng.integers(1 << 30)), options={"initial_error": err})
            info: dict = {}
            while True:
                _, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
            succ.append(bool(info["success"]))
            depth.append(float(info["insertion_depth"]))
            times.append(float(info["time"]))
        out[float(ang)] = {
            "success_rate": float(np.mean(succ)),
            "mean_depth": float(np.mean(depth)),
            "mean_time": float(np.mean(times)),
        }
    env.close()
    return out
