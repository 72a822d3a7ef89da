"""Insert and rotate (seed 001 sec. III, Fig. 7): a lugged shaft into an L-shaped bayonet slot, then
rotated to lock (``lfd_torch/InsertRotate-v0``).

Geometry and frames: :mod:`lfd_torch.sim.tasks.insert_rotate_scene` (2 mm clearance per direction,
45 deg lead-ins of 2 mm, a 30 deg rotation to the lock stop, the receptacle on a platform). The stiff
contact parameters of every task (:data:`~lfd_torch.sim.tasks.contact.STIFF_CONTACT`).

**Contacts allowed by phase.** The phase is a function of where the part is (part site = the shaft's
tip centre, ``p`` in the fixture frame, ``r = |p_xy|``; :meth:`InsertRotateEnv.contact_phase`):

==========  =======================================================  ===========================  ==========
phase       where                                                    the part may touch           max normal
                                                                                                  force per
                                                                                                  contact
==========  =======================================================  ===========================  ==========
approach    ``p_z > z_top + entry_margin`` or ``r > c + chamfer +    nothing                      --
            entry_margin`` (above / beside the receptacle)
insertion   otherwise, while the lug is above the lower band         lead-ins, upper band and      10 N
            (``p_z >= c + 0.5 mm``)                                  cheeks, back wall, lower
                                                                     band, floor (``bay_*``)
rotation    ``p_z < c + 0.5 mm`` (the lug is in the circumferential  lower band, its cheeks and   15 N
            slot)                                                    stop, upper band's underside,
                                                                     back wall, floor (not the
                                                                     lead-ins)
==========  =======================================================  ===========================  ==========

An **unexpected collision** is any other contact -- the robot touching anything but itself (also the
tool), the part touching the platform or the table, the part touching a receptacle group its phase
does not allow -- or an allowed contact whose normal force (``mj_contactForce``) exceeds its phase's
limit. With ``abort_on_collision=True`` (this task's default, seed 001's "the robot aborts the task
and keeps its position") the first one ends the episode (``failure_reason="unexpected_collision"``)
and ``info["first_collision"]`` records the physics step, the **policy step** (``collision_step``; a
policy reads its decaying variable ``x~`` from it), time, geom pair, the phase, the reason
(``"pair_not_allowed"`` / ``"force_above_limit"`` / ``"never_allowed"``), the normal force and the
phase's limit.

**Actions.** ``"joint"`` (default): 7 absolute joint targets [rad] tracked by the joint impedance
controller (:class:`~lfd_torch.sim.controllers.joint_impedance.JointImpedanceController`, Franka's
example gains, gravity compensated, 1 kHz), the target's change per env step rate-limited to
``max_joint_speed`` [rad/s] (a speed limit: 1 rad/s, under half of the Panda's 2.2-2.6 rad/s);
``"pose"`` / ``"delta"``: the Cartesian modes of every task.

**Safety envelope.** Measured at every env step: the part site must stay within ``envelope`` of the
fixture (|x|, |y| <= 0.25 m, z <= 0.30 m, and not more than 1.5 mm below the floor top); otherwise
the episode ends with ``failure_reason="left_workspace"``. The F/T force / moment limits of every task
(low-passed ``|f|`` 40 N, ``|m|`` 4 Nm) end it as ``excessive_force``.

**Success**: the lug below the upper band (``p_z < c``), on the axis within the clearance
(``r <= c``) and rotated to within ``lock_tolerance_deg`` (3 deg) of the lock stop.

**Start**: the part site drawn uniformly in ``start_box`` around ``start_center`` (fixture frame,
default 10 cm before and 11 cm above the receptacle, +-1 cm), the lug yawed ``-lock_deg`` (facing the
axial slot) plus a uniform ``+-start_yaw_deg`` (10 deg); reset options ``goal``, ``initial_pose`` and
``initial_joints`` (7 joint angles [rad]: the robot placed exactly there).

Not subclassed from base behaviour: the contact classification (the base monitor's geom-pair table
knows no phases or force limits) is a :class:`PhaseContactMonitor`, a subclass of
:class:`~lfd_torch.sim.tasks.monitor.TaskMonitor` that replaces ``unexpected_contacts``; the base
``AssemblyEnv`` is used as it is.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.robot.handles import set_joint_state
from lfd_torch.sim.robot.panda import JOINT_LOWER, JOINT_UPPER
from lfd_torch.sim.tasks.base import (
    AssemblyEnv,
    FailureReason,
    TaskConfig,
    option_vector,
    quat_from_axis_angle,
)
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.insert_rotate_scene import GEOM_GROUPS, BayonetSpec, insert_rotate_scene
from lfd_torch.sim.tasks.monitor import PART, CollisionEvent, TaskMonitor
from lfd_torch.sim.tasks.scenes import SceneSpec

__all__ = [
    "InsertRotateEnv",
    "PhaseContactMonitor",
    "PhasedCollisionEvent",
    "ContactRule",
    "PHASES",
    "DEFAULT_CONTACT_RULES",
]

#: the task's phases, in order
PHASES = ("approach", "insertion", "rotation")
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ContactRule:
    """Which receptacle groups (:data:`~lfd_torch.sim.tasks.insert_rotate_scene.GEOM_GROUPS`) the part
    may touch in a phase, and the largest normal force [N] of one such contact."""

    groups: frozenset[str]
    max_force: float


#: the phase table of the module docstring
DEFAULT_CONTACT_RULES: dict[str, ContactRule] = {
    "approach": ContactRule(frozenset(), 0.0),
    "insertion": ContactRule(frozenset({"lead_in", "upper", "back", "lower", "floor"}), 10.0),
    "rotation": ContactRule(frozenset({"upper", "back", "lower", "floor"}), 15.0),
}


@dataclass
class PhasedCollisionEvent(CollisionEvent):
    """A :class:`~lfd_torch.sim.tasks.monitor.CollisionEvent` with the phase rule that made it one.

    :ivar phase: the task phase at the contact. :ivar reason: ``"never_allowed"`` (robot, platform,
        table), ``"pair_not_allowed"`` (a receptacle group the phase does not allow) or
        ``"force_above_limit"``. :ivar normal_force: the contact's normal force [N] (NaN where not
        computed). :ivar force_limit: the phase's limit [N] (NaN for ``never_allowed``).
    """

    phase: str = ""
    reason: str = ""
    normal_force: float = float("nan")
    force_limit: float = float("nan")


class PhaseContactMonitor(TaskMonitor):
    """The base monitor with phase-dependent contact rules (module docstring).

    :param groups: (ngeom,) int8 receptacle group index per geom (-1: none), indices into ``group_names``.
    :param group_names: the group names. :param rules: phase -> :class:`ContactRule`.
    :param phase_of: the current phase (a name of :data:`PHASES`).
    """

    def __init__(
        self,
        *args: Any,
        groups: np.ndarray,
        group_names: tuple[str, ...],
        rules: dict[str, ContactRule],
        phase_of: Callable[[], str],
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.groups = groups
        self.group_names = group_names
        self.rules = rules
        self._phase_of = phase_of
        self._why: dict[int, tuple[str, str, float, float]] = {}
        self._force6 = np.zeros(6)

    def normal_force(self, i: int) -> float:
        """Normal force [N] of contact ``i`` (MuJoCo's contact frame, first component)."""
        mujoco.mj_contactForce(self.model, self.data, i, self._force6)
        return abs(float(self._force6[0]))

    def unexpected_contacts(self) -> list[int]:
        """Indices of the contacts that are unexpected now (module docstring); why each is kept for
        :meth:`record_collision`."""
        n = self.data.ncon
        if n == 0:
            return []
        codes = self._code_buf
        if n > codes.shape[0]:
            codes = self._code_buf = np.zeros(2 * n, dtype=np.int8)
        geom = self.data.contact.geom
        flags = _k.classify_contacts(geom, self.codes, codes)
        if not flags:
            return []
        phase = self._phase_of()
        why: dict[int, tuple[str, str, float, float]] = {}
        if flags & 1:
            for i in np.flatnonzero(codes[:n] == 1):
                why[int(i)] = (phase, "never_allowed", math.nan, math.nan)
        if flags & 2:
            rule = self.rules[phase]
            for i in np.flatnonzero(codes[:n] == 2):
                g1, g2 = int(geom[i, 0]), int(geom[i, 1])
                fixed = g2 if self.cat[g1] == PART else g1
                gi = int(self.groups[fixed])
                name = self.group_names[gi] if gi >= 0 else ""
                if name not in rule.groups:
                    why[int(i)] = (phase, "pair_not_allowed", self.normal_force(int(i)), rule.max_force)
                    continue
                f = self.normal_force(int(i))
                if f > rule.max_force:
                    why[int(i)] = (phase, "force_above_limit", f, rule.max_force)
        self._why = why
        return sorted(why)

    def record_collision(self, i: int) -> CollisionEvent:
        ev = super().record_collision(i)
        phase, reason, f, lim = self._why.get(i, (self._phase_of(), "", math.nan, math.nan))
        return PhasedCollisionEvent(
            **dataclasses.asdict(ev), phase=phase, reason=reason, normal_force=f, force_limit=lim
        )


class InsertRotateEnv(AssemblyEnv):
    """Seed 001's insert-and-rotate task (module docstring).

    :param bayonet: :class:`~lfd_torch.sim.tasks.insert_rotate_scene.BayonetSpec` (sizes; clearance 2 mm).
    :param clearance: shortcut for ``bayonet.clearance`` [m] per direction.
    :param contact_rules: phase -> :class:`ContactRule` (default :data:`DEFAULT_CONTACT_RULES`).
    :param entry_margin: margin of the approach phase's boundary [m] (module docstring).
    :param lock_tolerance_deg: success when the lug is within this of the lock stop.
    :param max_joint_speed: rate limit of the ``"joint"`` action's target [rad/s].
    :param start_center / start_box / start_yaw_deg: start distribution of the part site (fixture
        frame [m]) and of the lug's yaw around ``-lock_deg`` [deg].
    :param envelope: ``(|x|, |y|, z_max)`` of the safety envelope [m] (fixture frame, part site).
    """

    action_modes = ("joint", "pose", "delta")
    reset_options = (*AssemblyEnv.reset_options, "initial_joints")
    config_defaults = MappingProxyType(
        {
            "policy_rate": 50.0,
            "max_episode_time": 15.0,
            "force_limit": 40.0,
            "abort_on_collision": True,
            "action_mode": "joint",
        }
    )

    def __init__(
        self,
        bayonet: BayonetSpec | None = None,
        *,
        clearance: float | None = None,
        contact_rules: dict[str, ContactRule] | None = None,
        entry_margin: float = 0.003,
        lock_tolerance_deg: float = 3.0,
        max_joint_speed: float = 1.0,
        start_center: tuple[float, float, float] = (-0.10, 0.0, 0.11),
        start_box: tuple[float, float, float] = (0.01, 0.01, 0.01),
        start_yaw_deg: float = 10.0,
        envelope: tuple[float, float, float] = (0.25, 0.25, 0.30),
        contact: ContactParams = STIFF_CONTACT,
        config: TaskConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        spec = bayonet or BayonetSpec()
        if clearance is not None:
            spec = dataclasses.replace(spec, clearance=float(clearance))
        self.bayonet = spec
        self.contact = contact
        rules = dict(DEFAULT_CONTACT_RULES if contact_rules is None else contact_rules)
        if set(rules) != set(PHASES):
            raise ValueError(f"contact_rules must have exactly the phases {PHASES}, got {sorted(rules)}")
        unknown = sorted(set().union(*(r.groups for r in rules.values())) - set(GEOM_GROUPS))
        if unknown:
            raise ValueError(
                f"contact_rules name unknown groups {unknown}; the groups are {list(GEOM_GROUPS)}"
            )
        self.contact_rules = rules
        if not max_joint_speed > 0:
            raise ValueError(f"max_joint_speed must be > 0 rad/s, got {max_joint_speed!r}")
        self.entry_margin = float(entry_margin)
        self.lock_tolerance = math.radians(float(lock_tolerance_deg))
        self.max_joint_speed = float(max_joint_speed)
        self.start_center = np.asarray(start_center, float)
        self.start_box = np.asarray(start_box, float)
        self.start_yaw_deg = float(start_yaw_deg)
        self.envelope = tuple(float(v) for v in envelope)
        super().__init__(config, render_mode, **kwargs)
        m = self.model
        names = tuple(GEOM_GROUPS)
        groups = np.full(m.ngeom, -1, dtype=np.int8)
        for g in range(m.ngeom):
            nm = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            for k, prefix in enumerate(GEOM_GROUPS.values()):
                if nm.startswith(prefix):
                    groups[g] = k
        self.monitor = PhaseContactMonitor(
            m, self.driver.data, self.driver, self._geom_cat, self.cfg,
            self._is_success, self._in_assembly_zone, self.part_in_fixture,
            groups=groups, group_names=names, rules=rules, phase_of=self.contact_phase,
        )  # fmt: skip
        self._reset_bookkeeping()
        self._q_cmd = np.zeros(7)

    def _make_scene(self) -> SceneSpec:
        return insert_rotate_scene(self.bayonet, self.contact)

    # ------------------------------------------------------------------ phases / geometry
    def contact_phase(self, p_fix: np.ndarray | None = None) -> str:
        """The phase of the module docstring's table for the part site at ``p_fix`` (fixture frame;
        default: where it is now)."""
        p = self.part_in_fixture() if p_fix is None else np.asarray(p_fix, float)
        s, m = self.bayonet, self.entry_margin
        if p[2] > s.z_top + m or math.hypot(p[0], p[1]) > s.clearance + s.chamfer + m:
            return "approach"
        if p[2] < s.clearance + 0.0005:
            return "rotation"
        return "insertion"

    def lug_angle(self) -> float:
        """Yaw of the lug about the fixture z axis [rad] (0 = at the lock stop, ``-lock_deg`` = facing
        the axial slot)."""
        r = self.part_rotation_in_fixture()
        return float(math.atan2(r[1, 0], r[0, 0]))

    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        return self.contact_phase(p_fix) != "approach"

    def _insertion_depth(self) -> float:
        """Depth of the shaft tip below the receptacle's top face [m]."""
        return float(self.bayonet.z_top - self.part_in_fixture()[2])

    def _is_success(self) -> bool:
        p = self.part_in_fixture()
        c = self.bayonet.clearance
        return bool(p[2] < c and math.hypot(p[0], p[1]) <= c and abs(self.lug_angle()) <= self.lock_tolerance)

    # ------------------------------------------------------------------ reset
    def _validated_task_options(self, options: dict[str, Any]) -> dict[str, Any]:
        if "initial_joints" in options:
            q = option_vector(options["initial_joints"], "reset option 'initial_joints'", 7)
            if np.any(q < JOINT_LOWER) or np.any(q > JOINT_UPPER):
                raise ValueError(
                    f"reset option 'initial_joints' is outside the Panda's joint limits: {q.tolist()}"
                )
            options = {**options, "initial_joints": tuple(float(v) for v in q)}
        return options

    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        rng = self.np_random
        p = self.start_center + rng.uniform(-1.0, 1.0, 3) * self.start_box
        yaw = -math.radians(self.bayonet.lock_deg) + math.radians(rng.uniform(-1.0, 1.0) * self.start_yaw_deg)
        return self.fixture_to_ee_pose(p, quat_from_axis_angle(_Z, yaw))

    def _reset_task(self, options: dict[str, Any]) -> None:
        drv = self.driver
        if "initial_joints" in options:
            q = np.asarray(options["initial_joints"], float)
            set_joint_state(self.model, self.data, q, handles=drv.handles)
            p, quat = drv.ee_pose()
            drv.set_target(p, quat, np.zeros(6))
            drv.joint_controller.set_target(q)
            drv.controller(self.data)
            mujoco.mj_forward(self.model, self.data)
            self.initial_pose = (p.copy(), quat.copy())
            self._target_pos, self._target_quat = p.copy(), quat.copy()
        self._q_cmd = drv.joint_positions()

    # ------------------------------------------------------------------ actions
    def _task_action_space(self) -> gym.spaces.Box:
        return gym.spaces.Box(JOINT_LOWER.copy(), JOINT_UPPER.copy(), dtype=np.float64)

    def holding_action(self) -> np.ndarray:
        if self.cfg.action_mode == "joint":
            return self.driver.joint_positions()
        return super().holding_action()

    def _apply_task_action(self, a: np.ndarray) -> None:
        step = self.max_joint_speed * self.dt
        self._q_cmd = self._q_cmd + np.clip(a - self._q_cmd, -step, step)
        self.driver.set_joint_target(self._q_cmd)

    def commanded_joints(self) -> np.ndarray:
        """The joint target after the rate limit (7,) [rad]."""
        return self._q_cmd.copy()

    # ------------------------------------------------------------------ safety envelope
    def _run_physics(self, n: int) -> bool:
        stop = super()._run_physics(n)
        if stop:
            return True
        p = self.part_in_fixture()
        ex, ey, ez = self.envelope
        floor = -self.bayonet.clearance - 0.0015
        if abs(p[0]) > ex or abs(p[1]) > ey or p[2] > ez or p[2] < floor:
            self.failure = FailureReason.LEFT_WORKSPACE
            self.failure_detail = (
                f"part site at {np.round(p, 4).tolist()} (fixture frame) outside the envelope"
            )
            return True
        return False

    # ------------------------------------------------------------------ info
    def _info(self, success: bool) -> dict[str, Any]:
        info = super()._info(success)
        info["phase"] = self.contact_phase()
        info["lug_angle_deg"] = math.degrees(self.lug_angle())
        return info

    _SNAP_ATTRS = (*AssemblyEnv._SNAP_ATTRS, "_q_cmd")
