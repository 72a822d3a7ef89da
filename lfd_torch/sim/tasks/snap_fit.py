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
  the pinhole intrinsics and the world-from-camera pose for circle-detection localisation). It rides
  on the base body, so it sees the base the same wherever the base is; ``table_cam`` (added here) is
  the same camera fixed in the world above the nominal base position: the one the vision-guided
  approach (:mod:`lfd_torch.vision`) localises the base with. The red marker disc lies on the table
  beside the base's +y wall (moved here from under the wall's edge, where the wall hid part of it);
  ``n_distractors`` more discs of the same radius and colour are scattered on the table at each reset
  (seed 002 Fig. 16's cluttered scene).

Issue 16 changed the task in place (no result on it had been published):

* **Action scale.** The joint-offset bound was 0.02 rad on every joint, which moved the cover by
  10-12 mm per step through joints 1-4 (the pocket's clearance is 0.6 mm, the lead-in 1.5 mm);
  now each joint's bound is ``max_cover_step`` (2 mm) over the largest lever of that joint on the
  cover's bottom corners at the nominal start (:func:`cover_corner_jacobians`): no corner moves by more
  than 2 mm for one joint at its bound, and at most half the joint's torque range over its joint
  stiffness (``K_j * offset``: the torque a step asks of the impedance; this caps joints 5 and 7).
  Bounds [rad]: 0.0038, 0.0033, 0.0033, 0.0031, 0.02, 0.0081, 0.05 (:attr:`SnapFitEnv.max_joint_offset`).
* **Force limits.** The excessive-force limit was the eq. 4 band's top, 100 N. Pressing the aligned
  cover with the Cartesian impedance at 4 mm/s measured 5.5 N peak ``f_z`` on the latch ramps' first
  2 mm and 11.3 N over the snap (mean 7.3 N): the paper's reference forces are ~3 N along z and 2 N
  along x / y (sec. IV-A-2); the latches here need about three times that. The band is now (0, 40) N,
  so the limit is 40 N in the ``"joint_delta"`` mode: about 3.5 times the snap force. The ``"pose"`` /
  ``"delta"`` modes keep 100 N (the scripted teacher's Cartesian press reaches 46-54 N at the seat).
* **Safety (sec. III-C).** Every physics step checks the external joint torques ``tau_ext = tau_cmd -
  h(q, qd)`` (commanded motor torque minus gravity / Coriolis, i.e. the torque the joint feels from
  the contact and the impedance) against :data:`JOINT_TORQUE_RANGE` (the paper's ranges, tau_7 ours)
  -- failure ``joint_torque_limit``, ``failure_detail`` naming the joint -- and the cover's position
  against :class:`SnapWorkspace` (failure ``left_workspace``). The commanded joint offsets are bounded
  by the action space (above). A violation ends the episode as a failure with eq. 6's reward. These
  checks and the contact start belong to the ``"joint_delta"`` mode (the pose-adjustment skill); the
  ``"pose"`` / ``"delta"`` modes (the demonstrator's approach from afar) keep the base env's checks.
* **Episode start (sec. III-C's switch).** ``start_mode="contact"`` (default): after placing the cover
  above the base the env lowers it with the Cartesian impedance at ``approach_speed`` until
  :func:`contact_switch` fires (``|F_z| > F_th`` and ``|p_z| < p_th``, ``contact_force`` /
  ``contact_height``), then the DDPG episode begins (``info["contact_switch"]``). ``"above"`` starts
  at the placed pose (the earlier behaviour). A reset with ``initial_pose`` never descends.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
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

__all__ = [
    "SnapFitEnv",
    "SnapWorkspace",
    "JOINT_TORQUE_RANGE",
    "contact_switch",
    "cover_corner_jacobians",
    "resolved_rate_action",
]

#: Safety ranges of the external joint torques [Nm] (seed 002 sec. IV-A-2): ``tau_1, tau_3, tau_5,
#: tau_6`` in (-10, 10), ``tau_2`` in (-10, 25), ``tau_4`` in (-7, 5). The paper leaves ``tau_7`` open;
#: here (-5, 5): joint 7 turns the cover about the tool axis and carries only the contact's yaw moment
#: (at most ~0.2 Nm for the 2 N lateral reference force on the cover's 30 mm half-diagonal), so half
#: the other wrist joints' range leaves the same margin while stopping a cover twisted against a wall.
#: Measured in the aligned scripted press (4 mm/s): ``tau_2`` up to 5.7 Nm, ``tau_4`` down to
#: -3.2 Nm, ``tau_6`` down to -1.1 Nm, ``|tau_7|`` below 0.01 Nm -- inside every range.
JOINT_TORQUE_RANGE: tuple[tuple[float, float], ...] = (
    (-10.0, 10.0),
    (-10.0, 25.0),
    (-10.0, 10.0),
    (-7.0, 5.0),
    (-10.0, 10.0),
    (-10.0, 10.0),
    (-5.0, 5.0),
)


@dataclass(frozen=True)
class SnapWorkspace:
    """The cover's allowed region (seed 002 sec. III-C's end-effector range), in the base frame.

    :param lateral: bound of ``|x|`` and ``|y|`` of the cover's bottom centre [m] (default 8 mm: the
        pocket's lead-in is 1.5 mm, the start offset at most 2 mm).
    :param above: how far the cover bottom may rise above its start height [m].
    """

    lateral: float = 0.008
    above: float = 0.02

    def __post_init__(self) -> None:
        for name in ("lateral", "above"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"SnapWorkspace.{name} must be a finite length > 0 m, got {v!r}")


def contact_switch(f_z: float, p_z: float, f_th: float, p_th: float) -> bool:
    """Seed 002 sec. III-C's switch from the non-contact to the contact phase:
    ``|F_z| > F_th`` and ``|p_z| < p_th`` (``p_z``: the cover bottom's height above the seat [m])."""
    return bool(abs(f_z) > f_th and abs(p_z) < p_th)


def cover_corner_jacobians(env: SnapFitEnv) -> np.ndarray:
    """Translational Jacobians of the cover plate's 4 bottom corners w.r.t. the 7 arm joints, at the
    env's current state: (4, 3, 7) [m/rad]."""
    m, d = env.model, env.data
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "cover_plate")
    size = m.geom_size[g]
    rot = d.geom_xmat[g].reshape(3, 3)
    dofs = env.driver.handles.dof_adr
    out = np.empty((4, 3, 7))
    jacp = np.zeros((3, m.nv))
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        point = d.geom_xpos[g] + rot @ np.array([sx * size[0], sy * size[1], -size[2]])
        mujoco.mj_jac(m, d, jacp, None, point, int(m.geom_bodyid[g]))
        out[k] = jacp[:, dofs]
    return out


class SnapFitEnv(AssemblyEnv):
    """Seed 002's snap-fit task (see the module docstring).

    :param snap: :class:`SnapFitSpec` (sizes, latch spring).
    :param contact_force: force threshold ``F_th`` [N] marking contact.
    :param force_band: ``(f_min, f_max)`` [N] of eq. 4 on ``|f_z|`` at success (``f_max`` also bounds
        ``|f|`` as the excessive-force limit unless ``force_limit`` is given).
    :param step_max: episode length in policy steps (seed 002: 20).
    :param rho: balance coefficient of eq. 6.
    :param max_joint_offset: bound of one joint-offset action [rad], scalar or (7,); None (default):
        derived from ``max_cover_step`` (module docstring). After construction: the (7,) bounds.
    :param max_cover_step: the largest move of a cover corner that one joint at its bound may cause [m].
    :param start_offset: bounds of the random initial lateral offset [m] and yaw [deg].
    :param start_height: the cover bottom's start height above the wall tops [m].
    :param start_mode: ``"contact"`` (descend until :func:`contact_switch` fires, then the episode
        begins) or ``"above"`` (begin at the placed pose).
    :param contact_height: ``p_th`` of the switch [m] (default: wall height + 2 mm, i.e. the cover
        touches the base, not something above it).
    :param approach_speed: descent speed of the contact start [m/s].
    :param joint_torque_range: (7, 2) external joint-torque ranges [Nm] (default
        :data:`JOINT_TORQUE_RANGE`; None: not checked).
    :param workspace: :class:`SnapWorkspace` (None: not checked).
    :param n_distractors: red discs of the marker's size scattered on the table at each reset.
    """

    action_modes = ("joint_delta", "pose", "delta")
    observation_modes = ("multimodal26", "default")
    reset_options = (*AssemblyEnv.reset_options, "initial_offset")
    start_modes = ("contact", "above")
    #: fixture-frame position of the marker disc's centre [m] (on the table beside the +y wall)
    marker_position = (0.0, 0.034, -0.0078)
    marker_radius = 0.006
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
        force_band: tuple[float, float] = (0.0, 40.0),
        step_max: int = 20,
        rho: float = 1.0,
        max_joint_offset: float | Sequence[float] | None = None,
        max_cover_step: float = 0.002,
        start_offset: tuple[float, float] = (0.002, 3.0),
        start_height: float = 0.006,
        start_mode: str = "contact",
        contact_height: float | None = None,
        approach_speed: float = 0.01,
        joint_torque_range: Sequence[Sequence[float]] | None = JOINT_TORQUE_RANGE,
        workspace: SnapWorkspace | None = SnapWorkspace(),
        n_distractors: int = 0,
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
        self.max_cover_step = float(max_cover_step)
        if not (np.isfinite(self.max_cover_step) and self.max_cover_step > 0):
            raise ValueError(f"max_cover_step must be a finite length > 0 m, got {max_cover_step!r}")
        self.start_offset = start_offset
        self.start_height = float(start_height)
        if start_mode not in self.start_modes:
            raise ValueError(f"start_mode must be one of {self.start_modes}, got {start_mode!r}")
        self.start_mode = start_mode
        self.contact_height = (
            self.snap.wall_height + 0.002 if contact_height is None else float(contact_height)
        )
        self.approach_speed = float(approach_speed)
        if not (self.contact_height > 0 and self.approach_speed > 0):
            raise ValueError("contact_height and approach_speed must be > 0")
        if joint_torque_range is None:
            self.joint_torque_range = None
        else:
            jr = np.asarray(joint_torque_range, dtype=np.float64)
            if jr.shape != (7, 2) or not np.all(jr[:, 0] < jr[:, 1]):
                raise ValueError(f"joint_torque_range must be 7 (low, high) pairs with low < high, got {jr}")
            self.joint_torque_range = jr
        if workspace is not None and not isinstance(workspace, SnapWorkspace):
            raise TypeError(f"workspace must be a SnapWorkspace or None, got {type(workspace).__name__}")
        self.workspace = workspace
        self.n_distractors = int(n_distractors)
        if self.n_distractors < 0:
            raise ValueError(f"n_distractors must be >= 0, got {n_distractors!r}")
        self._offset_bound = np.full(7, 0.02)  # replaced below, once the robot can be placed
        self._step_max_default = int(step_max)
        self._contact_switch: dict[str, Any] = {"fired": False}
        self._in_approach = False
        mode = kwargs.get("action_mode") or (config.action_mode if config is not None else None)
        self._learner_mode = (mode or self.config_defaults["action_mode"]) == "joint_delta"
        super().__init__(config, render_mode, **kwargs)
        self.step_max = self.max_policy_steps
        m = self.model
        self._latch_q = [
            int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"latch_{t}")])
            for t in ("xp", "xn")
        ]
        self._cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "base_cam")
        marker = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "base_marker")
        m.geom_pos[marker] = self.marker_position
        self._distractors = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"distractor_{k}")
            for k in range(self.n_distractors)
        ]
        if self.driver.has_joints:
            self._asl = np.asarray(self.driver.handles.actuator_ids)
            self._dsl = np.asarray(self.driver.handles.dof_adr)
        if max_joint_offset is None:
            if self.driver.has_joints:
                self._offset_bound = self._derived_offset_bound()
        else:
            b = np.broadcast_to(np.asarray(max_joint_offset, dtype=np.float64), (7,)).copy()
            if not np.all(np.isfinite(b) & (b > 0)):
                raise ValueError(f"max_joint_offset must be > 0 rad, got {max_joint_offset!r}")
            self._offset_bound = b
        if self.driver.has_joints:
            self.driver.joint_controller.max_offset = self._offset_bound.copy()
        self.action_space = self._make_action_space()
        #: the safety limits and the contact start belong to the learning (joint-offset) mode; the
        #: pose / delta modes (the teacher's approach from afar) keep the base env's checks only
        self._safety_on = self.cfg.action_mode == "joint_delta" and self.driver.has_joints

    @property
    def max_joint_offset(self) -> np.ndarray:
        """Per-joint bound of one joint-offset action (7,) [rad] (a copy)."""
        return self._offset_bound.copy()

    def _derived_offset_bound(self) -> np.ndarray:
        """``max_cover_step`` over each joint's largest corner lever at the nominal aligned start."""
        self.set_goal(self._fixture_pos0, 0.0)
        p, q = self.fixture_to_ee_pose(np.array([0.0, 0.0, self.snap.wall_height + self.start_height]))
        self.driver.reset(p, q, seed=0)
        mujoco.mj_forward(self.model, self.data)
        lever = np.linalg.norm(cover_corner_jacobians(self), axis=1).max(axis=0)  # (7,)
        bound = self.max_cover_step / np.maximum(lever, 1e-9)
        if self.joint_torque_range is not None:
            # a step's impedance torque K_j * offset stays within half the joint's torque range (joint
            # 5's lever on the cover is ~15 mm: 2 mm would be 0.05 rad = 12.9 Nm at 250 Nm/rad)
            half = 0.5 * np.abs(self.joint_torque_range).min(axis=1)
            bound = np.minimum(bound, half / self.driver.joint_controller.stiffness)
        return bound

    def _config_defaults(self) -> dict[str, Any]:
        # seed 002: ``step_max`` env steps at 2 Hz; the excessive-force limit is the band's top in the
        # joint-offset mode; the pose / delta modes (the scripted teacher's Cartesian press reaches
        # 46-54 N at the seat) keep the earlier 100 N unless the band's top is higher
        return {
            **self.config_defaults,
            "max_episode_time": self._step_max_default / 2.0,
            "force_limit": self.force_band[1] if self._learner_mode else max(self.force_band[1], 100.0),
        }

    def _make_scene(self) -> SceneSpec:
        spec = snap_fit_scene(self.snap, self.contact)
        fp = spec.fixture_pos
        r = self.marker_radius
        extra = [  # the world-fixed camera and the clutter discs (placed at each reset)
            f'<camera name="table_cam" pos="{fp[0]} {fp[1]} {fp[2] + 0.45}" xyaxes="1 0 0 0 1 0" fovy="40"/>'
        ]
        extra += [
            f'<geom name="distractor_{k}" type="cylinder" size="{r} 0.0002" pos="0.8 {0.1 * k} 0.0002" '
            'rgba="0.8 0.1 0.1 1" contype="0" conaffinity="0"/>'
            for k in range(self.n_distractors)
        ]
        return dataclasses.replace(spec, worldbody_xml=spec.worldbody_xml + "\n".join(extra) + "\n")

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
        self._place_distractors()
        self._contact_switch = {"fired": False}
        if self._safety_on and self.start_mode == "contact" and "initial_pose" not in options:
            self._descend_to_contact()
        self._z_start = float(self.part_in_fixture()[2])

    def _place_distractors(self) -> None:
        """Scatter the clutter discs on the table in the camera's view, clear of the base (at least
        45 mm from its centre) and of each other (at least 3 radii apart)."""
        if not self._distractors:
            return
        rng = self.np_random
        m = self.model
        placed: list[np.ndarray] = []
        centre = self.fixture_pos[:2]
        marker = centre + self.fixture_rot[:2, :2] @ np.asarray(self.marker_position[:2])
        for g in self._distractors:
            for _ in range(200):
                xy = self._fixture_pos0[:2] + rng.uniform([-0.13, -0.1], [0.13, 0.1])
                far = (
                    np.linalg.norm(xy - centre) > 0.045
                    and np.linalg.norm(xy - marker) > 3 * self.marker_radius
                )
                if far and all(np.linalg.norm(xy - p) > 3 * self.marker_radius for p in placed):
                    break
            placed.append(xy)
            m.geom_pos[g] = (xy[0], xy[1], 0.0002)
        mujoco.mj_forward(m, self.data)

    def reach(self, pos: np.ndarray, quat: np.ndarray, duration: float) -> bool:
        """Move the EE to a pose along a minimum-jerk straight line in ``duration`` [s] with the
        Cartesian impedance (the vision-guided approach's reach; the base checks monitor it, the
        pose-adjustment safety limits do not). Returns False when the episode failed on the way.

        :param pos: (3,) EE position [m] (world). :param quat: (4,) EE orientation (w, x, y, z).
        """
        if self._needs_reset:
            raise RuntimeError(f"{self._needs_reset}: call reset() before reach()")
        p1 = np.asarray(pos, float).reshape(3)
        q1 = np.asarray(quat, float).reshape(4)
        q1 = q1 / np.linalg.norm(q1)
        if not (np.all(np.isfinite(p1)) and np.isfinite(duration) and duration > 0):
            raise ValueError(f"reach needs a finite position and duration > 0, got {p1}, {duration}")
        drv = self.driver
        p0, q0 = drv.ee_pose()
        if float(np.dot(q0, q1)) < 0:
            q1 = -q1
        chunk = 10
        n = max(1, int(round(duration / (chunk * self.model.opt.timestep))))
        self._in_approach = True
        try:
            for k in range(1, n + 1):
                s = k / n
                s = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
                q = (1 - s) * q0 + s * q1
                drv.set_target(p0 + s * (p1 - p0), q / np.linalg.norm(q), np.zeros(6))
                if self._run_physics(chunk):
                    return False
            self._target_pos, self._target_quat = p1.copy(), q1.copy()
            return True
        finally:
            self._in_approach = False

    def descend_to_contact(self) -> dict[str, Any]:
        """Lower the cover until :func:`contact_switch` fires (see :meth:`_descend_to_contact`); the
        pose-adjustment episode's travel ``p_z0`` starts there. Returns ``info["contact_switch"]``."""
        if self._needs_reset:
            raise RuntimeError(f"{self._needs_reset}: call reset() before descend_to_contact()")
        self._target_pos, self._target_quat = self.driver.ee_pose()
        self._descend_to_contact()
        self._z_start = float(self.part_in_fixture()[2])
        return dict(self._contact_switch)

    def _descend_to_contact(self) -> None:
        """Lower the cover (Cartesian impedance, ``approach_speed``) until :func:`contact_switch`
        fires or it has travelled its start height plus the wall height plus 5 mm."""
        self._in_approach = True
        try:
            self._descend()
        finally:
            self._in_approach = False

    def _descend(self) -> None:
        drv = self.driver
        p0, q0 = self._target_pos.copy(), self._target_quat.copy()
        chunk = 2  # physics steps between switch checks
        dz = self.approach_speed * chunk * self.model.opt.timestep
        travel = self.start_height + self.snap.wall_height + 0.005
        sw: dict[str, Any] = {"fired": False}
        for k in range(int(np.ceil(travel / dz))):
            drv.set_target(p0 - np.array([0.0, 0.0, (k + 1) * dz]), q0, np.zeros(6))
            if self._run_physics(chunk):
                break
            f_z, p_z = float(drv.wrench()[2]), float(self.part_in_fixture()[2])
            if contact_switch(f_z, p_z, self.contact_force, self.contact_height):
                sw = {"fired": True, "f_z": f_z, "p_z": p_z, "time": float(self.data.time)}
                break
        if not sw["fired"]:
            sw.update(
                f_z=float(drv.wrench()[2]), p_z=float(self.part_in_fixture()[2]), time=float(self.data.time)
            )
        self._contact_switch = sw

    def _monitor(self, i: int) -> bool:
        stop = super()._monitor(i)
        if stop or self.failure != FailureReason.NONE or not self._safety_on or self._in_approach:
            return stop
        d = self.data
        jr = self.joint_torque_range
        if jr is not None and self.driver.has_joints:
            tau = d.ctrl[self._asl] - d.qfrc_bias[self._dsl]
            bad = np.flatnonzero((tau <= jr[:, 0]) | (tau >= jr[:, 1]))
            if bad.size:
                j = int(bad[0])
                self.failure = FailureReason.JOINT_TORQUE_LIMIT
                lo, hi = jr[j]
                self.failure_detail = (
                    f"tau_{j + 1} = {tau[j]:.2f} Nm outside ({lo:g}, {hi:g}) at t = {d.time:.4f} s"
                )
                return True
        ws = self.workspace
        if ws is not None:
            p = self.part_in_fixture()
            top = self.snap.wall_height + self.start_height + ws.above
            if abs(p[0]) > ws.lateral or abs(p[1]) > ws.lateral:
                self.failure = FailureReason.LEFT_WORKSPACE
                self.failure_detail = (
                    f"cover {p[0] * 1e3:.1f}, {p[1] * 1e3:.1f} mm from the base centre: beyond the lateral "
                    f"bound {ws.lateral * 1e3:g} mm at t = {d.time:.4f} s"
                )
                return True
            if p[2] > top:
                self.failure = FailureReason.LEFT_WORKSPACE
                self.failure_detail = (
                    f"cover {p[2] * 1e3:.1f} mm above the seat (bound {top * 1e3:g} mm) at t = {d.time:.4f} s"
                )
                return True
        return False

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
        b = self._offset_bound.copy()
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
        info["contact_switch"] = dict(self._contact_switch)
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
        # travelled, clipped to [0, p_z0]: a cover lifted above its start (the contact press relaxing
        # when the joint impedance takes over) is "stuck at the entry", r = -rho (eq. 6's r_min)
        pz = min(max(self._z_start - float(self.part_in_fixture()[2]), 0.0), pz0)
        return -self.rho * abs(pz0 - pz) / max(pz0, 1e-9)

    # ------------------------------------------------------------------ camera
    def camera_parameters(
        self, width: int = 640, height: int = 480, camera: str = "base_cam"
    ) -> dict[str, np.ndarray]:
        """Pinhole model of ``camera`` (``base_cam`` or ``table_cam``): ``K`` (3, 3) intrinsics [px]
        and ``T_world_cam`` (4, 4).

        The camera frame is MuJoCo's (x right, y up, looking along -z); ``K`` maps camera-frame
        points with the OpenCV convention after flipping y and z (``[x, -y, -z]``).
        """
        m, d = self.model, self.data
        cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise ValueError(f"no camera {camera!r} in the snap-fit scene (base_cam, table_cam)")
        fovy = np.radians(m.cam_fovy[cid])
        f = 0.5 * height / np.tan(fovy / 2)
        k = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
        t = np.eye(4)
        t[:3, :3] = d.cam_xmat[cid].reshape(3, 3)
        t[:3, 3] = d.cam_xpos[cid]
        return {"K": k, "T_world_cam": t}


def resolved_rate_action(env: SnapFitEnv, down: float = 0.002) -> np.ndarray:
    """A scripted pose adjustment (not seed 002's; a reference that the task is solvable within its
    bounds): joint offsets (7,) [rad] that move the cover toward the pocket centre, ``down`` [m] lower
    and its yaw to the base's -- the pseudo-inverse of the part site's 6 x 7 Jacobian applied to that
    twist, scaled uniformly into the action bounds (clipping per joint would turn its direction).
    It reads the true base pose (the simulator's)."""
    m, d = env.model, env.data
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, env._part_site)
    jac = np.vstack([jacp, jacr])[:, env.driver.handles.dof_adr]
    p = env.part_in_fixture()
    r = env.part_rotation_in_fixture()
    twist = np.array([-p[0], -p[1], -float(down), 0.0, 0.0, -np.arctan2(r[1, 0], r[0, 0])])
    dq = np.linalg.lstsq(jac, twist, rcond=None)[0]
    high = env.action_space.high
    return dq * min(1.0, float(np.min(high / np.maximum(np.abs(dq), 1e-12))))
