"""PCB-like two-phase insertion (seed 000 sec. 3.1).

The held board (60 x 40 x 1.6 mm, two edge notches) approaches from a random initial pose to the
pre-assembly pose above a mouse-like bottom case, then is inserted: down between the case's long
walls (0.5 mm clearance, 1.5 mm lead-in), slid under the holder lip (slot 0.5 mm higher than the
board) and pressed down so its notches go over two locating pins (0.5 mm clearance) until it is
seated on four standoffs. The structured-light camera's holder (a post, an arm and the camera) and
a cable duct stand near the approach path: a trajectory that leaves the demonstrated envelope hits
them (an unexpected collision, with time and geom pair in ``info``).

* Frames: fixture frame = goal of the board's bottom centre (see :mod:`~lfd_torch.sim.tasks.scenes`);
  :meth:`PCBInsertionEnv.pre_assembly_pose` and ``goal_pos`` / ``goal_quat`` give the EE poses.
* Actions: ``"pose"`` (default, 14-d: EE position, quaternion, feed-forward wrench in the project
  convention, impedance phase 0 = approaching 6000 N/m ... 1 = assembling 3000 N/m: ``k_pos`` linear
  in the phase, the other gains by the seed 000 rule of :mod:`lfd_torch.impedance`) or ``"delta"``.
* Success: board bottom within 0.3 mm of the seat, centred within the pin clearance, tilt < 1 deg.
* ``randomize_goal=True`` moves the case +-2 cm in x / y and +-15 deg in yaw at each reset;
  ``reset(options={"goal": (pos, yaw)})`` sets it; ``options={"initial_pose": (pos, quat)}`` the start.

Task versions (``version``; a published version is frozen, a change is a new version):

* **v0** (``lfd_torch/PCBInsertion-v0``): square-topped box pins against the walls, a square lip
  edge, the slide 0.275 mm above the pin tops and 0.225 mm below the lip, no speed limit.
* **v1** (``lfd_torch/PCBInsertion-v1``, :data:`~lfd_torch.sim.tasks.scenes.pcb.PCB_V1`): the features
  of a real fixture -- round locating pins with bullet noses (lead-in 1.25 mm per side, 2.5x the
  notch clearance), the walls' 1.5 mm lead-ins (kept), a 1 mm chamfer on the lip's entry edge; the
  same clearances (0.5 mm board-to-case, notch-to-pin, board-to-lip); the slide path 0.5 mm above
  the pin tops and 0.5 mm under the lip; a **maximum Cartesian speed of 8 mm/s in the assembly zone**
  (:attr:`PCBInsertionEnv.assembly_speed_limit`), enforced on the commanded target for every action
  mode and every method; a teacher (:mod:`lfd_torch.sim.demonstrators`) that keeps >= 0.5 mm from
  every feature while approaching (closer demonstrations are discarded and redone with the next seed).
  Contact is part of the skill at the wall lead-ins and between the walls (0.25 mm per side: the
  board is guided), at the pin noses and flanks during the drop over the pins, on the standoffs
  (the seat) and in the final press; the nominal path clears the pin tops, the lip, the walls' tops
  and every obstacle by >= 0.5 mm.
* **v2** (``lfd_torch/PCBInsertion-v2``): v1's geometry, contact parameters, speed limit, teacher draws
  and demonstration seeds, with the teacher's two fixes of v1's measured flaws (README, "PCB task v2"):
  it records its final press until the board has been seated for 0.5 s (``teacher_seat_hold``; v1's
  demonstrations end at the first seated step, at the 0.3 mm success threshold, and the assembling
  TP-GMR's plan ended 0.2-0.56 mm above the seat), and its approach keeps the robot's links >= 0.5 mm
  from the fixed obstacles (``robot_clearance``, :meth:`PCBInsertionEnv.robot_clearances`; closer
  demonstrations are redone like v1's close board approaches).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import quat_to_matrix
from lfd_torch.sim.tasks.base import AssemblyEnv, TaskConfig, quat_from_axis_angle, quat_mul
from lfd_torch.sim.tasks.clearance import (
    Boxes,
    aabb_gap,
    box_box_distance,
    box_capsule_distance,
    box_cylinder_distance,
)
from lfd_torch.sim.tasks.contact import STIFF_CONTACT, ContactParams
from lfd_torch.sim.tasks.monitor import FixtureZone
from lfd_torch.sim.tasks.scenes import PCBSpec, SceneSpec, pcb_insertion_scene
from lfd_torch.sim.tasks.scenes.common import floating_scene_xml
from lfd_torch.sim.tasks.scenes.pcb import PCB_V1

__all__ = ["PCBInsertionEnv", "PinMargins", "PCB_VERSIONS", "PCB_VERSION_KEYS_V2", "FEATURE_GROUPS"]

#: the task versions and what they fix (the module docstring): geometry, the assembly-zone speed
#: limit [m/s] (None: none) and the teacher's minimum approach clearance [m] (None: not checked)
PCB_VERSIONS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {
        "v0": MappingProxyType({"pcb": PCBSpec(), "assembly_speed_limit": None, "approach_clearance": None}),
        "v1": MappingProxyType({"pcb": PCB_V1, "assembly_speed_limit": 0.008, "approach_clearance": 0.0005}),
        # v2 = v1 + the teacher's two fixes of v1's measured flaws (module docstring): its links keep
        # >= 0.5 mm from the fixed obstacles while approaching, and it records a hold at the seat [s]
        "v2": MappingProxyType(
            {
                "pcb": PCB_V1,
                "assembly_speed_limit": 0.008,
                "approach_clearance": 0.0005,
                "robot_clearance": 0.0005,
                "teacher_seat_hold": 0.5,
            }
        ),
    }
)

#: the keys a later version added to :data:`PCB_VERSIONS` (absent = None in the earlier versions)
PCB_VERSION_KEYS_V2: tuple[str, ...] = ("robot_clearance", "teacher_seat_hold")

#: the fixture / scene features whose clearance to the board is measured
#: (:meth:`PCBInsertionEnv.feature_clearances`), by geom-name prefix
FEATURE_GROUPS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "pins": ("case_pin",),
        "walls": ("case_wall", "case_leadin"),
        "lip": ("holder_",),
        "seat": ("case_floor", "case_standoff"),
        "obstacles": ("obstacle_", "table"),
    }
)


@dataclass(frozen=True)
class PinMargins:
    """How closely a board path passes the locating pins (:meth:`PCBInsertionEnv.pin_margins`) [m].

    :ivar over_pins: smallest height of the board bottom above the pin tops while the notches are
        *not* over the pins (``|x| or |y| > clearance / 2``), the board is inside the case and has not yet
        dropped past the pin tops for the last time; < 0 means the path runs the board into the pin tops.
        NaN when the path never does this.
    :ivar drop_offset: the larger of ``|x|``, ``|y|`` where the board bottom last crosses the pin-top
        height going down (the notches must be within ``clearance / 2`` there). NaN without a crossing.
    :ivar pin_clearance: ``clearance / 2``, the ``drop_offset`` limit.
    """

    over_pins: float
    drop_offset: float
    pin_clearance: float


class PCBInsertionEnv(AssemblyEnv):
    """Seed 000's PCB assembly task (see the module docstring).

    :param clearance: board-to-case / notch-to-pin / slot clearance [m] (0.5 mm nominal; the paper's
        tolerance is 0.5 +- 0.1 mm).
    :param pcb: full :class:`PCBSpec` (overrides ``clearance`` and the version's geometry).
    :param pre_assembly_height: height of the board bottom above the case walls at the pre-assembly
        pose [m].
    :param version: ``"v0"``, ``"v1"`` or ``"v2"`` (:data:`PCB_VERSIONS`, module docstring): the
        geometry, the speed limit and the teacher's clearances / hold of that task version.
    :param assembly_speed_limit: override of the version's assembly-zone speed limit [m/s] (None: the
        version's; ``0`` or ``inf``: no limit) -- a variant of the task, not the task.
    """

    action_modes = ("pose", "delta")
    observation_modes = ("default",)
    config_defaults = MappingProxyType(
        {"policy_rate": 50.0, "max_episode_time": 30.0, "action_mode": "pose", "force_limit": 60.0}
    )

    goal_offset_range = 0.02
    goal_yaw_range_deg = 15.0

    def __init__(
        self,
        clearance: float = 0.0005,
        *,
        pcb: PCBSpec | None = None,
        pre_assembly_height: float = 0.015,
        contact: ContactParams = STIFF_CONTACT,
        version: str = "v0",
        assembly_speed_limit: float | None = None,
        config: TaskConfig | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        if version not in PCB_VERSIONS:
            raise ValueError(f"version must be one of {sorted(PCB_VERSIONS)}, got {version!r}")
        v = PCB_VERSIONS[version]
        self.version = version
        base_spec: PCBSpec = v["pcb"]
        if pcb is None and float(clearance) != base_spec.clearance:
            pcb = dataclasses.replace(base_spec, clearance=float(clearance))
        self.pcb = pcb or base_spec
        self.contact = contact
        self.pre_assembly_height = float(pre_assembly_height)
        limit = v["assembly_speed_limit"] if assembly_speed_limit is None else float(assembly_speed_limit)
        if limit is not None and not (limit >= 0.0):
            raise ValueError(f"assembly_speed_limit must be >= 0 [m/s] or None, got {assembly_speed_limit!r}")
        #: the largest Cartesian speed [m/s] of the commanded target while the board or the target is in
        #: the assembly zone (None: no limit; see :meth:`_limit_target`)
        self.assembly_speed_limit: float | None = None if not limit or math.isinf(limit) else float(limit)
        #: the teacher's minimum clearance to every feature while approaching [m] (None: not checked)
        self.approach_clearance: float | None = v["approach_clearance"]
        #: the teacher's minimum clearance of the robot's links to the fixed obstacles while approaching
        #: [m] (:meth:`robot_clearances`; None: not checked, v0 / v1)
        self.robot_clearance: float | None = v.get("robot_clearance")
        #: how long [s] the teacher keeps recording with the board seated after the first seated step
        #: (None: the demonstration ends at that step, v0 / v1)
        self.teacher_seat_hold: float | None = v.get("teacher_seat_hold")
        super().__init__(config, render_mode, **kwargs)
        self._limit_step = None if self.assembly_speed_limit is None else self.assembly_speed_limit * self.dt
        self._make_feature_pairs()
        self._make_robot_pairs()

    def _make_scene(self) -> SceneSpec:
        return pcb_insertion_scene(self.pcb, self.contact)

    # ------------------------------------------------------------------ poses

    def pre_assembly_point(self) -> np.ndarray:
        """Board-bottom position of the pre-assembly pose in the fixture frame (3,)."""
        return np.array([-self.pcb.slide, 0.0, self.pcb.wall_height + self.pre_assembly_height])

    def pre_assembly_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Nominal pre-assembly EE pose (world): above the case entry, aligned with the goal."""
        return self.fixture_to_ee_pose(self.pre_assembly_point())

    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        rng = self.np_random
        post = self.fixture_pos[:2] + np.array([-0.09, 0.19])
        for _ in range(100):
            rel = np.array([rng.uniform(-0.17, -0.07), rng.uniform(-0.13, 0.13), rng.uniform(0.10, 0.22)])
            p = self.fixture_pos + rel
            if np.linalg.norm(p[:2] - post) > 0.07:
                break
        yaw = np.radians(rng.uniform(-30.0, 30.0))
        tilt_axis = rng.normal(size=2)
        tilt = np.radians(rng.uniform(0.0, 12.0))
        q_rel = quat_mul(
            quat_from_axis_angle(np.array([0, 0, 1.0]), yaw),
            quat_from_axis_angle(np.array([tilt_axis[0], tilt_axis[1], 0.0]), tilt),
        )
        _, q = self.fixture_to_ee_pose(np.zeros(3), q_rel)
        return p, q

    # ------------------------------------------------------------------ speed limit
    def _apply_action(self, a: np.ndarray) -> None:
        if self._limit_step is not None and self.cfg.action_mode in ("pose", "delta"):
            a = self._limit_target(a)
        super()._apply_action(a)

    def _limit_target(self, a: np.ndarray) -> np.ndarray:
        """The action with its target step capped at ``assembly_speed_limit * dt`` (Euclidean, position)
        while the board or the new target is in the assembly zone (:meth:`_in_assembly_zone` of the part
        site); elsewhere, and for the orientation, the action is unchanged. The same for every method:
        ``"pose"`` caps the step from the current target, ``"delta"`` the increment."""
        step_max = self._limit_step
        assert step_max is not None
        if self.cfg.action_mode == "pose":
            q = a[3:7]
            n = math.sqrt(q.dot(q))
            q = self._target_quat if n < 1e-6 else q / n
            step = a[:3] - self._target_pos
        else:
            q = self._target_quat
            step = a[:3] * self.delta_scale[0]
        d = math.sqrt(step.dot(step))
        if d <= step_max:
            return a
        target = self._target_pos + step
        part = target + quat_to_matrix(q) @ self.spec_scene.part_offset
        in_zone = self._in_assembly_zone(
            self.fixture_rot.T @ (part - self.fixture_pos)
        ) or self._in_assembly_zone(self.part_in_fixture())
        if not in_zone:
            return a
        out = a.copy()
        out[:3] = (
            (self._target_pos + step * (step_max / d))
            if self.cfg.action_mode == "pose"
            else a[:3] * (step_max / d)
        )
        return out

    # ------------------------------------------------------------------ clearances
    #: clearances farther than this are reported as this [m]
    clearance_range: float = 0.01

    def _make_feature_pairs(self) -> None:
        """Build the clearance model (the task scene with the held part on a free carrier, for the geoms'
        world poses without touching the simulation) and the feature geom tables per group."""
        m = mujoco.MjModel.from_xml_string(
            floating_scene_xml(self.spec_scene, np.zeros(3), np.array([1.0, 0, 0, 0]))
        )
        carrier = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "held_part")
        self._clear_model, self._clear_data = m, mujoco.MjData(m)
        self._clear_fixture = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "fixture")
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        part = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == carrier]
        group = {}
        for g in range(m.ngeom):
            for k, prefixes in enumerate(FEATURE_GROUPS.values()):
                if g not in part and names[g].startswith(prefixes):
                    group[g] = k
                    break
        box_t, cap_t = int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        for g in list(group) + part:
            if int(m.geom_type[g]) not in (box_t, cap_t, int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
                raise ValueError(f"clearances: geom {names[g]!r} is not a box, capsule or cylinder")
        self._clear_part = np.array(part)
        self._clear_boxes = np.array([g for g in group if int(m.geom_type[g]) == box_t], dtype=np.int64)
        self._clear_caps = np.array([g for g in group if int(m.geom_type[g]) == cap_t], dtype=np.int64)
        self._clear_box_group = np.array([group[g] for g in self._clear_boxes], dtype=np.int64)
        self._clear_cap_group = np.array([group[g] for g in self._clear_caps], dtype=np.int64)

    def _make_robot_pairs(self) -> None:
        """The robot-link / fixed-obstacle geom pairs of :meth:`robot_clearances`: every robot collision
        geom (capsules and cylinders) against every geom named ``obstacle_*`` (the camera post, the camera,
        the cable duct; boxes) and the table (except the links bolted to it: link 0 and link 1)."""
        m = self.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        robot = [int(g) for g in self.driver.robot_geoms]
        obstacles = [g for g in range(m.ngeom) if names[g].startswith(("obstacle_", "table"))]
        box_t = int(mujoco.mjtGeom.mjGEOM_BOX)
        kinds = {int(mujoco.mjtGeom.mjGEOM_CAPSULE): 0, int(mujoco.mjtGeom.mjGEOM_CYLINDER): 1}
        base = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("panda_link0", "panda_link1")}
        pairs = []
        for o in obstacles:
            if int(m.geom_type[o]) != box_t:
                raise ValueError(f"robot clearances: obstacle geom {names[o]!r} is not a box")
            for g in robot:
                if int(m.geom_type[g]) not in kinds:
                    raise ValueError(
                        f"robot clearances: robot geom {names[g]!r} is not a capsule or cylinder"
                    )
                if names[o].startswith("table") and int(m.geom_bodyid[g]) in base:
                    continue
                pairs.append((g, o, kinds[int(m.geom_type[g])]))
        p = np.array(pairs, dtype=np.int64).reshape(-1, 3)
        self._robot_pairs = p
        self._robot_pair_names = [(names[g], names[o]) for g, o, _ in pairs]
        self._robot_obstacles = sorted({names[o] for o in obstacles})
        self._robot_data = mujoco.MjData(m)

    def robot_clearances(self, distmax: float | None = None) -> dict[str, Any]:
        """Smallest distance [m] of the robot's collision geoms (links, flange, tool) to the fixed
        obstacles (:meth:`_make_robot_pairs`) at the current joint positions: ``{"clearance": m, "link":
        geom name, "obstacle": geom name}`` of the closest pair (capped at ``distmax``, default
        :attr:`clearance_range`; then ``link`` / ``obstacle`` are None). Capsule-box distances are exact,
        cylinder-box ones a certified lower bound within 0.1 um (:mod:`~lfd_torch.sim.tasks.clearance`);
        touching or overlapping reads <= 0. The link poses come from forward kinematics of the current
        ``qpos`` in a separate ``MjData`` (the simulation state is not touched)."""
        m, d = self.model, self._robot_data
        d.qpos[:] = self.data.qpos
        mujoco.mj_kinematics(m, d)
        cap = self.clearance_range if distmax is None else float(distmax)
        g, o, kind = self._robot_pairs.T
        xmat = d.geom_xmat.reshape(-1, 3, 3)
        gc, ga = d.geom_xpos[g], xmat[g][:, :, 2]
        rad, half = m.geom_size[g, 0], m.geom_size[g, 1]
        oc, orot, oh = d.geom_xpos[o], xmat[o], m.geom_size[o]
        ge = np.abs(ga) * half[:, None] + rad[:, None]  # the capsule's world AABB (covers the cylinder's)
        oe = np.einsum("nij,nj->ni", np.abs(orot), oh)
        near = np.flatnonzero(aabb_gap(gc, ge, oc, oe) < cap)
        dist = np.full(len(g), cap)
        caps = near[kind[near] == 0]
        if caps.size:
            axis = ga[caps] * half[caps, None]
            dist[caps] = box_capsule_distance(
                Boxes(oc[caps], orot[caps], oh[caps]), gc[caps] - axis, gc[caps] + axis, rad[caps]
            )
        cyls = near[kind[near] == 1]
        if cyls.size:
            dist[cyls] = box_cylinder_distance(
                Boxes(oc[cyls], orot[cyls], oh[cyls]), gc[cyls], ga[cyls], rad[cyls], half[cyls]
            )
        k = int(np.argmin(dist))
        if dist[k] >= cap:
            return {"clearance": cap, "link": None, "obstacle": None}
        link, obstacle = self._robot_pair_names[k]
        return {"clearance": float(dist[k]), "link": link, "obstacle": obstacle}

    def feature_clearances(
        self,
        groups: tuple[str, ...] | None = None,
        pose: tuple[np.ndarray, np.ndarray] | None = None,
        distmax: float | None = None,
    ) -> dict[str, float]:
        """Smallest signed distance [m] between the held board (and its stem) and each feature group of
        :data:`FEATURE_GROUPS` (pins, walls, lip, seat, obstacles; ``groups``: only these) at the current
        EE pose (``pose``: at this EE position (3,) and quaternion (4,) instead; negative:
        penetration; capped at ``distmax``, default :attr:`clearance_range`): exact for boxes and capsules
        (:mod:`~lfd_torch.sim.tasks.clearance`); the stem cylinder counts as its bounding box (up to
        2.5 mm conservative at its corners). The geoms' poses come from a separate clearance model (the
        same scene, the part on a free carrier at the EE pose, the fixture where the env's is), so the
        simulation state is not touched."""
        m, d = self._clear_model, self._clear_data
        p, q = (
            self.driver.ee_pose()
            if pose is None
            else (np.asarray(pose[0], float), np.asarray(pose[1], float))
        )
        d.qpos[:3] = p
        d.qpos[3:7] = q
        m.body_pos[self._clear_fixture] = self.model.body_pos[self._fixture]
        m.body_quat[self._clear_fixture] = self.model.body_quat[self._fixture]
        mujoco.mj_kinematics(m, d)
        xmat = d.geom_xmat.reshape(-1, 3, 3)
        part = self._clear_part
        size = m.geom_size[part].copy()
        cyl = m.geom_type[part] == int(mujoco.mjtGeom.mjGEOM_CYLINDER)
        size[cyl] = np.c_[size[cyl, 0], size[cyl, 0], size[cyl, 1]]  # (radius, half height) -> box
        pc, pr = d.geom_xpos[part], xmat[part]
        pe = np.einsum("nij,nj->ni", np.abs(pr), size)  # world AABB half extents
        names = list(FEATURE_GROUPS)
        want = names if groups is None else list(groups)
        unknown = sorted(set(want) - set(names))
        if unknown:
            raise ValueError(f"unknown feature group(s) {unknown}; the groups are {names}")
        ks = [names.index(g) for g in want]
        cap = self.clearance_range if distmax is None else float(distmax)
        out = np.full(len(FEATURE_GROUPS), cap)
        keep = np.isin(self._clear_box_group, ks)
        fb, fbg = self._clear_boxes[keep], self._clear_box_group[keep]
        keep = np.isin(self._clear_cap_group, ks)
        fk, fkg = self._clear_caps[keep], self._clear_cap_group[keep]
        if fb.size:
            fc, fr, fh = d.geom_xpos[fb], xmat[fb], m.geom_size[fb]
            fe = np.einsum("nij,nj->ni", np.abs(fr), fh)
            i, j = np.nonzero(aabb_gap(pc[:, None], pe[:, None], fc[None], fe[None]) < cap)
            if i.size:
                dist = box_box_distance(Boxes(pc[i], pr[i], size[i]), Boxes(fc[j], fr[j], fh[j]))
                np.minimum.at(out, fbg[j], dist)
        if fk.size:
            axis = xmat[fk][:, :, 2] * m.geom_size[fk, 1:2]
            cc, rad = d.geom_xpos[fk], m.geom_size[fk, 0]
            ce = np.abs(axis) + rad[:, None]
            i, j = np.nonzero(aabb_gap(pc[:, None], pe[:, None], cc[None], ce[None]) < cap)
            if i.size:
                dist = box_capsule_distance(
                    Boxes(pc[i], pr[i], size[i]), cc[j] - axis[j], cc[j] + axis[j], rad[j]
                )
                np.minimum.at(out, fkg[j], dist)
        return {names[k]: float(out[k]) for k in ks}

    # ------------------------------------------------------------------ task geometry
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        s = self.pcb
        return bool(
            -s.length / 2 - s.slide - 0.006 < p_fix[0] < s.length / 2 + 0.006
            and abs(p_fix[1]) < s.width / 2 + 0.006
            and p_fix[2] < s.wall_height + 0.01
        )

    def cspace_outlines_xz(self) -> list[tuple[str, np.ndarray]]:
        """Where the board's bottom centre (the part site) cannot go in the fixture's x-z plane (y = 0,
        board level): ``(label, (K, 2) polyline [m])`` per feature, for plots of the assembling phase --
        the pins (the board's notches pass them only within the clearance, funnelled by the v1
        pin noses), the holder lip's underside (minus the board thickness, from where the board's +x
        end reaches it, with its chamfer), the case's x walls below their tops, and the seat."""
        s = self.pcb
        c, t, hp, top = s.clearance, s.thickness, s.pin_height, s.wall_height
        x_lo, x_hi = -s.length / 2 - s.slide - 0.002 + s.length / 2, c / 2  # x walls (board ends)
        half = c / 2
        # the +x wall keeps the board at x <= c / 2, so only the pins' -x side bounds it: the notch edge
        # meets the pin's flank at x = -c / 2 and its top (or, v1, its nose) from there on
        if s.pin_nose == "bullet":
            r = (s.notch - c) / 2
            a = np.linspace(0.0, np.pi / 2, 12)
            nose = np.c_[
                -half - r * (1 - np.cos(a)), hp - r + r * np.sin(a)
            ]  # (-half, hp - r) ... (-half - r, hp)
            pins = np.vstack([[x_lo, hp], nose[::-1], [-half, 0.0]])
        else:
            pins = np.array([[x_lo, hp], [-half, hp], [-half, 0.0]])
        lx0 = s.length / 2 - s.lip_length - s.length / 2  # board x where its +x end reaches the lip
        zl = s.lip_bottom - t
        ch = s.lip_chamfer
        lip = np.array([[x_hi, zl], [lx0 + ch, zl], [lx0, zl + ch], [lx0, zl + 0.003 + t]])
        return [
            ("pins", pins),
            ("lip", lip),
            ("x walls", np.array([[x_lo, top], [x_lo, 0.0], [x_hi, 0.0], [x_hi, top]])),
        ]

    def _assembly_zone(self) -> FixtureZone:
        s = self.pcb  # the bounds of _in_assembly_zone, the same expressions
        w = s.width / 2 + 0.006
        return FixtureZone(
            lo=(-s.length / 2 - s.slide - 0.006, -w, -math.inf),
            hi=(s.length / 2 + 0.006, w, s.wall_height + 0.01),
        )

    def pin_margins(self, part_points: np.ndarray) -> PinMargins:
        """Margins of a path of part-site fixture points ``(N, 3)`` (e.g. :meth:`ee_to_fixture` of a plan
        or of a demonstration) to the locating pins: see :class:`PinMargins`."""
        p = np.asarray(part_points, float)
        if p.ndim != 2 or p.shape[-1] != 3 or p.shape[0] < 2:
            raise ValueError(f"part_points must be (N >= 2, 3), got {p.shape}")
        s = self.pcb
        half = s.clearance / 2
        z = p[:, 2] - s.pin_height
        down = np.flatnonzero((z[:-1] >= 0) & (z[1:] < 0))
        if down.size:
            k = int(down[-1])
            a = z[k] / (z[k] - z[k + 1])  # linear interpolation to the crossing
            xy = p[k, :2] + a * (p[k + 1, :2] - p[k, :2])
            drop = float(np.abs(xy).max())
            before = np.arange(p.shape[0]) <= k
        else:
            drop = float("nan")
            before = np.ones(p.shape[0], dtype=bool)
        # before the final drop (afterwards the notches straddle the pins and the board may touch their sides)
        inside = before & (p[:, 2] < s.wall_height) & (np.abs(p[:, 1]) < s.width / 2)
        off_pins = inside & (np.maximum(np.abs(p[:, 0]), np.abs(p[:, 1])) > half)
        over = float(z[off_pins].min()) if off_pins.any() else float("nan")
        return PinMargins(over, drop, half)

    def _insertion_depth(self) -> float:
        """Depth of the board bottom below the case wall tops [m] (= wall height when seated)."""
        return float(self.pcb.wall_height - self.part_in_fixture()[2])

    def seated(self) -> bool:
        """Board on its standoffs, over the pins, level."""
        p = self.part_in_fixture()
        r22 = float(self.part_rotation_in_fixture()[2, 2])
        tilt = math.degrees(math.acos(min(1.0, max(-1.0, r22))))
        c = self.pcb.clearance
        return bool(p[2] < 3e-4 and abs(p[0]) < c / 2 + 2e-4 and abs(p[1]) < c / 2 + 2e-4 and tilt < 1.0)

    def _is_success(self) -> bool:
        return self.seated()
