"""Snap-fit of a cover onto a base with spring-loaded latches (seed 002 sec. IV).

The base has a pocket (0.6 mm clearance, lead-in chamfers) and two latches, each a slide joint with
a pre-loaded spring (1500 N/m) and a 45 deg ramp over a flat catch. Pressing the cover down pushes
the latches out; when its top passes below the catches the springs snap them back over the cover
edge (engaged). Light latches need the stiff contacts (with MuJoCo's defaults the cover is pushed
through them) and a reflected inertia (``armature``) on their joints.

* Contact is marked by a force threshold: ``info["in_contact"]`` is ``|f_z| > contact_force`` (2 N,
  seed 002's ``F_th``) -- the switch from the non-contact to the contact phase.
* Observations: ``"multimodal26"`` (default) -- seed 002 eq. 1: 7 joint angles [rad], 7 joint
  torques [Nm] (commanded motor torques), EE position [m] (world = robot base frame), EE Euler
  angles ``(alpha, beta, gamma)`` [rad] in the **extrinsic x-y-z** convention ``R = Rz(gamma)
  Ry(beta) Rx(alpha)`` (:func:`~lfd_torch.sim.tasks.base.euler_xyz_from_mat`; SciPy
  ``as_euler("xyz")``), 6-d wrench (project convention: environment on part, world axes, moment
  about the EE site). ``"default"``: the 33-d state.
* Actions: ``"joint_delta"`` (default) -- seed 002 eq. 2, 7 joint-angle increments [rad] (bounded by
  ``max_joint_offset``) added to a joint-impedance target; ``"pose"`` / ``"delta"``.
* Reward (seed 002 eq. 4-6), given once at the end of the episode: success (eq. 4: cover at depth
  ``l`` with ``f_min <= |f_z| <= f_max``, here also both latches engaged) gives ``1 - step /
  step_max``; a failure gives ``-rho |p_z0 - p_z| / p_z0`` (``p_z0`` the depth to travel, ``p_z`` the
  depth reached); 0 on the other steps.
* A calibrated camera ``base_cam`` looks down on the base (:meth:`SnapFitEnv.camera_parameters` gives
  the pinhole intrinsics and the world-from-camera pose for circle-detection localisation).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from lfd_torch.sim.tasks.base import (
    AssemblyEnv,
    FailureReason,
    TaskConfig,
    euler_xyz_from_mat,
    option_vector,
    quat_from_axis_angle,
)
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.monitor import FixtureZone
from lfd_torch.sim.tasks.scenes import SceneSpec, SnapFitSpec, snap_fit_scene

__all__ = ["SnapFitEnv"]


class SnapFitEnv(AssemblyEnv):
    """Seed 002's snap-fit task (see the module docstring).

    :param snap: :class:`SnapFitSpec` (sizes, latch spring).
    :param contact_force: force threshold ``F_th`` [N] marking contact.
    :param force_band: ``(f_min, f_max)`` [N] of eq. 4 on ``|f_z|`` at success (``f_max`` also bounds
        ``|f|`` as the excessive-force limit unless ``force_limit`` is given).
    :param step_max: episode length in policy steps (seed 002: 20).
    :param rho: balance coefficient of eq. 6.
    :param max_joint_offset: bound of one joint-offset action [rad].
    :param start_offset: bounds of the random initial lateral offset [m] and yaw [deg].
    """

    action_modes = ("joint_delta", "pose", "delta")
    observation_modes = ("multimodal26", "default")
    reset_options = (*AssemblyEnv.reset_options, "initial_offset")
    #: and, per instance, ``max_episode_time = step_max / 2`` and ``force_limit = force_band[1]``
    config_defaults = MappingProxyType(
        {"policy_rate": 2.0, "action_mode": "joint_delta", "observation_mode": "multimodal26"}
    )

    goal_offset_range = 0.03
    goal_yaw_range_deg = 20.0

    def __init__(
        self,
        snap: SnapFitSpec | None = None,
        *,
        contact_force: float = 2.0,
        force_band: tuple[float, float] = (0.0, 100.0),
        step_max: int = 20,
        rho: float = 1.0,
        max_joint_offset: float = 0.02,
        start_offset: tuple[float, float] = (0.002, 3.0),
        start_height: float = 0.006,
        contact: ContactParams = STIFF_CONTACT,
        config: TaskConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        self.snap = snap or SnapFitSpec()
        self.contact = contact
        self.contact_force = float(contact_force)
        self.force_band = (float(force_band[0]), float(force_band[1]))
        self.rho = float(rho)
        self.max_joint_offset = float(max_joint_offset)
        self.start_offset = start_offset
        self.start_height = float(start_height)
        self._step_max_default = int(step_max)
        super().__init__(config, render_mode, **kwargs)
        self.step_max = self.max_policy_steps
        m = self.model
        self._latch_q = [
            int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"latch_{t}")])
            for t in ("xp", "xn")
        ]
        self._cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "base_cam")

    def _config_defaults(self) -> dict[str, Any]:
        # seed 002: ``step_max`` env steps at 2 Hz; the excessive-force limit is the band's top
        return {
            **self.config_defaults,
            "max_episode_time": self._step_max_default / 2.0,
            "force_limit": self.force_band[1],
        }

    def _make_scene(self) -> SceneSpec:
        return snap_fit_scene(self.snap, self.contact)

    # ------------------------------------------------------------------ poses

    def _validated_task_options(self, options: dict[str, Any]) -> dict[str, Any]:
        if "initial_offset" in options:
            v = option_vector(options["initial_offset"], "reset option 'initial_offset' (dx, dy, yaw_deg)", 3)
            options = {**options, "initial_offset": tuple(float(x) for x in v)}
        return options

    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        rng = self.np_random
        if "initial_offset" in options:
            dx, dy, yaw_deg = options["initial_offset"]
        else:
            r, ymax = self.start_offset
            dx, dy = rng.uniform(-r, r, size=2)
            yaw_deg = rng.uniform(-ymax, ymax)
        self.initial_offset = (float(dx), float(dy), float(yaw_deg))
        q_rel = quat_from_axis_angle(np.array([0, 0, 1.0]), np.radians(yaw_deg))
        return self.fixture_to_ee_pose(np.array([dx, dy, self.snap.wall_height + self.start_height]), q_rel)

    def _reset_task(self, options: dict[str, Any]) -> None:
        self._z_start = float(self.part_in_fixture()[2])

    # ------------------------------------------------------------------ task geometry
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        s = self.snap
        return bool(
            abs(p_fix[0]) < s.length / 2 + 0.008
            and abs(p_fix[1]) < s.width / 2 + 0.008
            and p_fix[2] < s.wall_height + 0.02
        )

    def _assembly_zone(self) -> FixtureZone:
        s = self.snap  # the bounds of _in_assembly_zone, the same expressions
        x, y = s.length / 2 + 0.008, s.width / 2 + 0.008
        return FixtureZone(lo=(-x, -y, -np.inf), hi=(x, y, s.wall_height + 0.02))

    def _insertion_depth(self) -> float:
        """Depth of the cover bottom below the wall tops [m] (= wall height when seated)."""
        return float(self.snap.wall_height - self.part_in_fixture()[2])

    def latch_positions(self) -> np.ndarray:
        """Latch slide-joint positions (2,) [m] (0 = rest, > 0 = pushed out)."""
        return self.data.qpos[self._latch_q].copy()

    def latched(self) -> bool:
        """Cover seated below both catches with both latches back over it (each latch back to within
        half its tooth overlap of rest, i.e. the tooth still covers the cover edge)."""
        p = self.part_in_fixture()
        return bool(p[2] < 3e-4 and np.all(self.latch_positions() < 0.5 * self.snap.latch_overlap))

    def _is_success(self) -> bool:
        return self.latched()

    def in_contact(self) -> bool:
        """Seed 002's contact flag: ``|f_z| > F_th``."""
        return bool(abs(self.driver.wrench()[2]) > self.contact_force)

    # ------------------------------------------------------------------ actions / observations
    def _task_action_space(self) -> gym.spaces.Box:
        b = np.full(7, self.max_joint_offset)
        return gym.spaces.Box(-b, b, dtype=np.float64)

    def _apply_task_action(self, a: np.ndarray) -> None:
        self.driver.apply_joint_offset(a)

    def multimodal_state(self) -> np.ndarray:
        """Seed 002 eq. 1 (26,): q (7), tau (7), EE position (3), Euler xyz (3), wrench (6)."""
        p = self.data.site_xpos[self.driver.ee_site]
        e = euler_xyz_from_mat(self.data.site_xmat[self.driver.ee_site].reshape(3, 3))
        return np.concatenate(
            [self.driver.joint_positions(), self.driver.joint_torques(), p, e, self.driver.wrench()]
        )

    def _task_observation(self, probe: bool = False) -> np.ndarray:
        return np.zeros(26) if probe else self.multimodal_state()

    def _info(self, success: bool) -> dict[str, Any]:
        info = super()._info(success)
        info["in_contact"] = bool(abs(info["wrench"][2]) > self.contact_force)
        info["latch_positions"] = self.latch_positions()
        return info

    def _reward(self, success: bool, failure: FailureReason) -> float:
        last = success or failure != FailureReason.NONE or self._policy_steps >= self.step_max
        if not last:
            return 0.0
        if success:
            fz = abs(self.driver.wrench()[2])
            lo, hi = self.force_band
            if lo <= fz <= hi or self._reached:
                return 1.0 - self._policy_steps / self.step_max
        pz0 = self._z_start  # distance to travel to the seat
        pz = self._z_start - float(self.part_in_fixture()[2])  # travelled
        return -self.rho * abs(pz0 - pz) / max(pz0, 1e-9)

    # ------------------------------------------------------------------ camera
    def camera_parameters(self, width: int = 640, height: int = 480) -> dict[str, np.ndarray]:
        """Pinhole model of ``base_cam``: ``K`` (3, 3) intrinsics [px] and ``T_world_cam`` (4, 4).

        The camera frame is MuJoCo's (x right, y up, looking along -z); ``K`` maps camera-frame
        points with the OpenCV convention after flipping y and z (``[x, -y, -z]``).
        """
        m, d = self.model, self.data
        fovy = np.radians(m.cam_fovy[self._cam])
        f = 0.5 * height / np.tan(fovy / 2)
        k = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
        t = np.eye(4)
        t[:3, :3] = d.cam_xmat[self._cam].reshape(3, 3)
        t[:3, 3] = d.cam_xpos[self._cam]
        return {"K": k, "T_world_cam": t}
