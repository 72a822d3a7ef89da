"""Reach planning above the localised base, the switch to contact, and the full assembly (seed 002
sec. III-A step 5, sec. III-C, Fig. 23).

* :func:`pre_contact_pose` -- the EE pose that puts the cover ``height`` above the wall tops of the
  base *as estimated* (aligned with the base, yaw 0: one circle gives no yaw);
* :func:`vision_approach` -- image -> :class:`~lfd_torch.vision.localize.BaseLocalizer` -> reach
  (minimum-jerk straight line, Cartesian impedance, :meth:`SnapFitEnv.reach`) -> descent until
  ``|F_z| > F_th`` and ``|p_z| < p_th`` (:meth:`SnapFitEnv.descend_to_contact`);
* :func:`full_assembly` -- the whole sequence from a start away from the base: vision approach, then
  the pose-adjustment policy's joint offsets (``env.step``) until the cover latches or the episode
  ends. Returns the phases' simulated and wall times.

What the contact phase absorbs: the snap-fit's lead-in is 1.5 mm wide (plus half the 0.6 mm
clearance), and the pose-adjustment skill is trained on starts offset by up to 2 mm (the env's
``start_offset``); a localisation error beyond that lands the cover on the wall top outside the
trained range.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from lfd_torch.vision.camera import TableCamera
from lfd_torch.vision.localize import BaseLocalizer, Localization

__all__ = ["pre_contact_pose", "vision_approach", "full_assembly"]


def pre_contact_pose(
    env: Any, base_position: np.ndarray, height: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """EE pose (position (3,), quaternion (4,)) with the cover ``height`` [m] (default the env's
    ``start_height``) above the wall tops of a base at ``base_position`` (3,) [m], yaw 0."""
    from lfd_torch.sim.tasks.base import EE_DOWN

    h = env.start_height if height is None else float(height)
    b = np.asarray(base_position, float).reshape(3)
    part = b + np.array([0.0, 0.0, env.snap.wall_height + h])
    return part - env.spec_scene.part_offset * np.array([1.0, 1.0, -1.0]), EE_DOWN.copy()


def vision_approach(
    env: Any,
    camera: TableCamera,
    localizer: BaseLocalizer | None = None,
    *,
    reach_speed: float = 0.15,
    min_reach_time: float = 0.4,
) -> dict[str, Any]:
    """Localise the base in the camera image, reach above it, descend to the contact switch.

    :param env: a :class:`~lfd_torch.sim.tasks.SnapFitEnv` after ``reset`` (joint-offset mode).
    :param camera: the env's :class:`TableCamera`; :param localizer: default ``camera.localizer()``.
    :param reach_speed: average Cartesian speed of the reach [m/s] (its duration: distance / speed,
        at least ``min_reach_time`` s).
    :returns: ``localization`` (:class:`Localization`), ``error`` (2,) estimated - true base xy [m],
        ``reach_ok``, ``contact_switch`` (the env's), ``sim_time`` [s] and ``wall_time`` [s] of the
        reach and descent, ``localize_s``.
    """
    loc = localizer or camera.localizer()
    t_wall = time.perf_counter()
    t_sim = float(env.data.time)
    found: Localization = loc.locate(camera.image())
    out: dict[str, Any] = {"localization": found, "localize_s": found.seconds}
    if not found.found:
        out.update(reach_ok=False, contact_switch={"fired": False}, error=np.full(2, np.nan))
        return out
    out["error"] = found.position[:2] - env.fixture_pos[:2]
    p, q = pre_contact_pose(env, found.position)
    dist = float(np.linalg.norm(p - env.driver.ee_pose()[0]))
    ok = env.reach(p, q, max(min_reach_time, dist / reach_speed))
    out["reach_ok"] = ok
    out["contact_switch"] = env.descend_to_contact() if ok else {"fired": False}
    out["sim_time"] = float(env.data.time) - t_sim
    out["wall_time"] = time.perf_counter() - t_wall
    return out


def full_assembly(
    env: Any,
    camera: TableCamera,
    act: Callable[[np.ndarray], np.ndarray],
    *,
    seed: int,
    base_position: np.ndarray,
    start_position: np.ndarray,
    localizer: BaseLocalizer | None = None,
) -> dict[str, Any]:
    """Fig. 23: from ``start_position`` (EE, world, pointing down) away from the base at
    ``base_position`` (3,): vision approach, then ``act(observation) -> joint offsets`` until the
    episode ends. Returns the approach's results plus ``success``, ``failure_reason``, ``steps``,
    ``return``, ``sim_time`` / ``wall_time`` of the whole assembly and of the pose adjustment."""
    from lfd_torch.sim.tasks.base import EE_DOWN

    b = np.asarray(base_position, float).reshape(3)
    obs, info = env.reset(
        seed=seed,
        options={
            "goal": (tuple(b), 0.0),
            "initial_pose": (tuple(np.asarray(start_position, float)), tuple(EE_DOWN)),
        },
    )
    t0_sim, t0_wall = float(env.data.time), time.perf_counter()
    res = vision_approach(env, camera, localizer)
    res.update(success=False, steps=0, failure_reason="approach_failed", episode_return=0.0)
    if res.get("reach_ok") and res["contact_switch"].get("fired"):
        obs = env.multimodal_state()
        t1_sim, t1_wall = float(env.data.time), time.perf_counter()
        ret, k = 0.0, 0
        while k < env.step_max:
            obs, r, term, trunc, info = env.step(act(obs))
            ret += float(r)
            k += 1
            if term or trunc:
                break
        res.update(
            success=bool(info["success"]), steps=k, failure_reason=str(info["failure_reason"]),
            episode_return=ret, adjust_sim_time=float(env.data.time) - t1_sim,
            adjust_wall_time=time.perf_counter() - t1_wall,
        )  # fmt: skip
    res["total_sim_time"] = float(env.data.time) - t0_sim
    res["total_wall_time"] = time.perf_counter() - t0_wall
    return res
