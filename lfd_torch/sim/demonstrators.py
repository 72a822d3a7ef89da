"""Scripted demonstrators that behave like a kinesthetic teacher (seed 000 sec. 3.1 / 3.3).

A demonstration has two phases:

1. **approaching** -- from a random initial pose to the pre-assembly pose along a curved path (a
   lifted, laterally bent via point), with non-constant speed (cubic Hermite spline through the
   waypoints, random segment durations), a *hesitation* (a short slow creep mid-way), a small
   *overshoot* past the pre-assembly pose and one or two *re-alignments* around it (the "jagged"
   demonstrations of seed 000 sec. 3.3). The teacher's pre-assembly pose is scattered around the
   nominal one (about 1 mm, 0.7 deg); the path runs through it with non-zero speed, so no pause marks
   the switch.
2. **assembling** -- the task's insertion motion in the fixture frame (piecewise, slow, stopping at
   each feature), with the compliant gains (seed 000 sec. 3.2: 6000 -> 3000 N/m, switched online).

The teacher's hand corrupts the wrench while teaching (a smooth push of a few newtons on the part,
seen by the wrist sensor). As in seed 000 sec. 3.1, the assembling phase is then **replayed**: the
simulation returns to the state at the switch and the robot plays back the demonstrated motion (the
commanded reference, without the hand) to record a clean wrench. The stored demonstration is the
teaching pass until the switch and the replay after it; ``extras["wrench_teaching"]`` keeps the
corrupted wrench of the teaching pass for comparison.

A demonstration ends at the first step at the goal (board seated, peg at depth, cover latched), as
the episode does; ``record_demonstrations(..., hold_after_success=True)`` records the rest of the
teacher's motion (the final press and hold) too. PCB task v2's teacher
(:attr:`PCBInsertionEnv.teacher_seat_hold`) keeps recording its final press for 0.5 s of continuous
seat after the first seated step, so the demonstration ends at the seat, not at the success threshold,
and checks its robot's links against the fixed obstacles while approaching
(:attr:`PCBInsertionEnv.robot_clearance`, the same discard-and-redo rule as the board's clearances).

Recorded at ``fps`` (100 Hz): timestamps, joint positions / velocities / torques, EE pose, wrench
(project convention: environment on part, world axes, moment about the EE site; the mean over the
physics steps of each 10 ms sample), the 14-d pose
command (``action``), phase labels (0 approaching, 1 assembling), frames (initial = measured start
EE pose, goal = EE pose at the goal, switch = EE pose *measured* at the switch) and the success flag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from lfd_torch.data.demonstration import Demonstration, DemonstrationSet, Pose
from lfd_torch.geometry.quat_np import quat_slerp
from lfd_torch.sim.tasks.base import AssemblyEnv, TaskConfig, quat_from_axis_angle, quat_mul
from lfd_torch.sim.tasks.pcb_insertion import PCB_VERSIONS, PCBInsertionEnv
from lfd_torch.sim.tasks.peg_in_hole import PegInHoleEnv
from lfd_torch.sim.tasks.snap_fit import SnapFitEnv

__all__ = [
    "DemoStyle",
    "Waypoint",
    "ScriptedDemonstrator",
    "make_demo_env",
    "TASK_NAMES",
    "PHASE_NAMES",
    "record_demonstrations",
    "to_demonstration",
    "TEACHER_STYLES",
    "teacher_style",
]

PHASE_NAMES = ("approaching", "assembling")
TASK_NAMES = ("pcb_insertion", "peg_in_hole", "snap_fit")
_TASK_TEXT = {
    "pcb_insertion": "insert the PCB through the holder into the case and press it onto the pins",
    "peg_in_hole": "insert the peg into the hole",
    "snap_fit": "snap the cover onto the base",
}


@dataclass
class DemoStyle:
    """How human-like the teacher is (all random draws are uniform in +-range or [lo, hi]).

    :param speed: (lo, hi) mean approach speed [m/s].
    :param scatter_pos / scatter_rot_deg: std of the teacher's pre-assembly pose around the nominal.
    :param overshoot: (lo, hi) overshoot past the pre-assembly pose [m].
    :param realign: (lo, hi) number of re-alignment corrections.
    :param realign_size: std of a re-alignment correction [m].
    :param hesitation: (lo, hi) duration of the mid-approach hesitation [s].
    :param hand_force: (lo, hi) amplitude of the hand's push while teaching [N].
    :param assembly_speed: (lo, hi) speed of the assembling motion [m/s].
    :param switch_speed: (lo, hi) speed [m/s] from the pre-assembly pose to the first assembling point.
    :param corner_creep: PCB task: height [m] above the slide where the teacher pauses and creeps down
        to the slide height at ``creep_speed`` (0: no creep, v0). The compliant arm lags the hand by
        ~``damping * speed / stiffness`` (0.2 mm at 7 mm/s) and releases it past a stop; the creep keeps
        that overshoot below the slide's margin to the pin tops, as a careful human slows down there.
    :param creep_speed: (lo, hi) speed of the creep [m/s].
    """

    speed: tuple[float, float] = (0.10, 0.18)
    scatter_pos: float = 0.001
    scatter_rot_deg: float = 0.7
    overshoot: tuple[float, float] = (0.002, 0.005)
    realign: tuple[int, int] = (1, 2)
    realign_size: float = 0.0012
    hesitation: tuple[float, float] = (0.15, 0.4)
    hand_force: tuple[float, float] = (2.0, 5.0)
    assembly_speed: tuple[float, float] = (0.008, 0.015)
    switch_speed: tuple[float, float] = (0.02, 0.04)
    corner_creep: float = 0.0
    creep_speed: tuple[float, float] = (0.0015, 0.0025)


#: the teacher of each PCB task version (:attr:`PCBInsertionEnv.version`): v0 the original one; v1 slows
#: down near contact, below the task's 8 mm/s assembly-zone limit (4-5.3 mm/s mean from the pre-assembly
#: pose on; the cubic segments peak at 1.5x their mean, <= 8 mm/s), and pauses 1 mm above the slide height
#: to creep down the last millimetre at 1.5-2.5 mm/s, as a careful human does; every other draw as v0;
#: v2 draws as v1.
#: Tasks without versions use ``DemoStyle()``.
TEACHER_STYLES: dict[str, DemoStyle] = {
    "v0": DemoStyle(),
    "v1": DemoStyle(assembly_speed=(0.004, 0.0053), switch_speed=(0.004, 0.0053), corner_creep=0.001),
    # v2: v1's draws; the hold at the seat and the links' clearance check are task-version parameters
    # (PCB_VERSIONS["v2"]: teacher_seat_hold, robot_clearance)
    "v2": DemoStyle(assembly_speed=(0.004, 0.0053), switch_speed=(0.004, 0.0053), corner_creep=0.001),
}


def teacher_style(env: AssemblyEnv) -> DemoStyle:
    """The teacher's :class:`DemoStyle` for ``env`` (:data:`TEACHER_STYLES` by its task version)."""
    return TEACHER_STYLES[getattr(env, "version", "v0")]


@dataclass
class Waypoint:
    """A pose the reference passes at time ``t`` with velocity ``v`` (None = 0), in world frame."""

    t: float
    p: np.ndarray
    q: np.ndarray
    v: np.ndarray | None = None
    phase: int = 0
    ff: np.ndarray | None = None  # feed-forward wrench from here on (project convention)


class Reference:
    """Piecewise cubic-Hermite position + slerp orientation through :class:`Waypoint` s."""

    def __init__(self, wps: list[Waypoint]) -> None:
        self.wps = wps
        self.t = np.array([w.t for w in wps])

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
        wps = self.wps
        if t >= self.t[-1]:
            w = wps[-1]
            return w.p.copy(), w.q.copy(), w.phase, (np.zeros(6) if w.ff is None else w.ff)
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        i = max(0, min(i, len(wps) - 2))
        a, b = wps[i], wps[i + 1]
        h = b.t - a.t
        s = (t - a.t) / h
        va = np.zeros(3) if a.v is None else a.v
        vb = np.zeros(3) if b.v is None else b.v
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        p = h00 * a.p + h10 * h * va + h01 * b.p + h11 * h * vb
        sm = s * s * (3 - 2 * s)
        q = quat_slerp(a.q, b.q, sm)
        ff_a = np.zeros(6) if a.ff is None else a.ff
        ff_b = np.zeros(6) if b.ff is None else b.ff
        return p, q, b.phase, ff_a + sm * (ff_b - ff_a)


def _small_rotation(rng: np.random.Generator, std_deg: float) -> np.ndarray:
    v = rng.normal(size=3) * np.radians(std_deg)
    a = float(np.linalg.norm(v))
    return np.array([1.0, 0, 0, 0]) if a < 1e-12 else quat_from_axis_angle(v, a)


class ScriptedDemonstrator:
    """Human-like teacher for one of the task envs (see the module docstring).

    :param task: ``"pcb_insertion"``, ``"peg_in_hole"`` or ``"snap_fit"`` (or ``"trunk_reach"`` /
        ``"trunk_track"``: :func:`lfd_torch.sim.trunk.teacher.record_trunk_demonstrations`).
    :param env: the env to demonstrate in (Cartesian ``"pose"`` action mode); default
        :func:`make_demo_env` (``fps`` policy rate).
    :param style: :class:`DemoStyle`.
    :param fps: recording rate [Hz] (= the env's policy rate).
    :param replay: replay the assembling phase for a clean wrench (seed 000 sec. 3.1).
    """

    def __init__(
        self,
        task: str,
        env: AssemblyEnv | None = None,
        style: DemoStyle | None = None,
        fps: float = 100.0,
        replay: bool = True,
    ) -> None:
        if task not in TASK_NAMES:
            raise ValueError(f"task must be one of {TASK_NAMES}, got {task!r}")
        self.task = task
        self.fps = float(fps)
        self.env = env or make_demo_env(task, fps)
        if self.env.cfg.action_mode != "pose":
            raise ValueError("the demonstrator drives the env's 'pose' action mode")
        if abs(self.env.cfg.policy_rate - self.fps) > 1e-9:
            raise ValueError(f"env policy_rate {self.env.cfg.policy_rate} must equal fps {self.fps}")
        self.style = style or teacher_style(self.env)
        self.replay = replay
        #: measure the clearances to the task's features at every recorded step (the env must have
        #: ``feature_clearances``; default: where the task version checks the teacher's approach)
        self.measure_clearances = getattr(self.env, "approach_clearance", None) is not None
        #: also measure the robot's links against the fixed obstacles while approaching (PCB v2)
        self.measure_robot = getattr(self.env, "robot_clearance", None) is not None
        #: seconds of continuous seat recorded after the first seated step (PCB v2; None: stop there,
        #: unless the env does not terminate on success, when the whole reference is recorded)
        self.seat_hold: float | None = getattr(self.env, "teacher_seat_hold", None)
        if self.seat_hold is not None and self.env.cfg.terminate_on_success:
            self.seat_hold = None  # the env ends the episode at the first seated step (v1's protocol)

    # ------------------------------------------------------------------ task scripts (fixture frame)
    def _start_pose(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
        """Random initial EE pose for tasks whose env starts close to the hole (None: env samples)."""
        env = self.env
        if self.task == "pcb_insertion":
            return None
        pre = self._pre_point()
        rel = np.array([rng.uniform(-0.10, -0.04), rng.uniform(-0.08, 0.08), rng.uniform(0.06, 0.14)])
        p_fix = pre + rel
        q_rel = quat_mul(
            quat_from_axis_angle(np.array([0, 0, 1.0]), np.radians(rng.uniform(-25, 25))),
            _small_rotation(rng, 5.0),
        )
        return env.fixture_to_ee_pose(p_fix, q_rel)

    def _pre_point(self) -> np.ndarray:
        env = self.env
        if isinstance(env, PCBInsertionEnv):
            return env.pre_assembly_point()
        if isinstance(env, PegInHoleEnv):
            return np.array([0.0, 0.0, env.peg.chamfer + 0.012])
        assert isinstance(env, SnapFitEnv)
        return np.array([0.0, 0.0, env.snap.wall_height + 0.010])

    def _assembly_points(self, rng: np.random.Generator) -> list[tuple]:
        """(fixture point of the part site, dwell [s], feed-forward force z [N] or None[, speed [m/s] of
        the segment to it]) per waypoint."""
        env = self.env
        if isinstance(env, PCBInsertionEnv):
            s = env.pcb
            zs = env.spec_scene.params["slide_height"]
            x0 = -s.slide
            pts = [
                (np.array([x0, 0.0, s.wall_height + 0.002]), 0.0, None),
                (np.array([x0, 0.0, zs]), rng.uniform(0.1, 0.25), None),
                (np.array([0.0, 0.0, zs]), rng.uniform(0.15, 0.3), None),
                (np.array([0.0, 0.0, -0.0015]), 0.8, np.array([0, 0, 6.0])),
            ]
            creep = self.style.corner_creep
            if creep > 0:  # pause above the slide height, creep down the rest (the corner's margin)
                pts.insert(1, (np.array([x0, 0.0, zs + creep]), 0.0, None))
                pts[2] = (*pts[2], rng.uniform(*self.style.creep_speed))
            return pts
        if isinstance(env, PegInHoleEnv):
            return [
                (np.array([0.0, 0.0, env.peg.chamfer + 0.002]), 0.0, None),
                (np.array([0.0, 0.0, -env.goal_depth - 0.0015]), 0.3, None),
            ]
        assert isinstance(env, SnapFitEnv)
        sp = env.snap
        return [
            (np.array([0.0, 0.0, sp.wall_height + 0.002]), 0.0, None),
            (np.array([0.0, 0.0, sp.thickness + sp.latch_overlap + 0.0015]), rng.uniform(0.1, 0.2), None),
            (np.array([0.0, 0.0, -0.0025]), 0.8, np.array([0, 0, 5.0])),
        ]

    # ------------------------------------------------------------------ reference
    def plan(self, rng: np.random.Generator) -> tuple[Reference, float]:
        """The teacher's reference for the current episode and the switch time [s]."""
        env, st = self.env, self.style
        p0, q0 = env.initial_pose
        pre_fix = self._pre_point()
        p_pre_nom, q_pre_nom = env.fixture_to_ee_pose(pre_fix)
        # the teacher's pre-assembly pose: scattered around the nominal one
        p_pre = p_pre_nom + np.clip(
            rng.normal(size=3) * st.scatter_pos, -2.5 * st.scatter_pos, 2.5 * st.scatter_pos
        )
        q_pre = quat_mul(_small_rotation(rng, st.scatter_rot_deg), q_pre_nom)
        speed = rng.uniform(*st.speed)
        d = p_pre - p0
        dist = float(np.linalg.norm(d))
        u = d / max(dist, 1e-9)
        side = np.cross(u, np.array([0, 0, 1.0]))
        side = side / max(np.linalg.norm(side), 1e-9)
        via = p0 + 0.55 * d + np.array([0, 0, rng.uniform(0.015, 0.045)]) + side * rng.uniform(-0.025, 0.025)
        q_via = quat_slerp(q0, q_pre, 0.9)
        wps = [Waypoint(0.0, p0, q0)]
        t = 0.0
        t += max(0.35, 0.55 * dist / speed * rng.uniform(0.8, 1.25))
        # hesitation: a slow creep around the via point
        creep = u * rng.uniform(0.002, 0.006)
        wps.append(Waypoint(t, via, q_via, v=u * speed * 0.6))
        t += rng.uniform(*st.hesitation)
        wps.append(Waypoint(t, via + creep, q_via, v=u * speed * 0.15))
        t += max(0.35, 0.45 * dist / speed * rng.uniform(0.8, 1.25))
        # overshoot past the pre-assembly pose, then re-align (jagged)
        u_h = np.array([u[0], u[1], 0.0]) / max(float(np.hypot(u[0], u[1])), 1e-9)
        over = (
            p_pre
            + u_h * rng.uniform(*st.overshoot)
            + side * rng.normal() * 0.001
            + np.array([0, 0, abs(rng.normal()) * 0.001])
        )
        wps.append(Waypoint(t, over, quat_mul(_small_rotation(rng, 1.0), q_pre)))
        for _ in range(int(rng.integers(st.realign[0], st.realign[1] + 1))):
            t += rng.uniform(0.25, 0.5)
            corr = p_pre + rng.normal(size=3) * st.realign_size
            wps.append(Waypoint(t, corr, quat_mul(_small_rotation(rng, 0.8), q_pre)))
        t += rng.uniform(0.25, 0.45)
        # the switch: reached with a non-zero speed towards the first assembling point (no pause)
        pts = self._assembly_points(rng)
        first_p, _ = env.fixture_to_ee_pose(pts[0][0])
        v_sw = first_p - p_pre
        dur0 = max(0.3, float(np.linalg.norm(v_sw)) / rng.uniform(*st.switch_speed))
        wps.append(Waypoint(t, p_pre, q_pre, v=0.6 * v_sw / dur0))
        t_switch = t
        # Catmull-Rom-like velocities at the intermediate approach waypoints without a set velocity
        for k in range(1, len(wps) - 1):
            if wps[k].v is None:
                wps[k].v = 0.5 * (wps[k + 1].p - wps[k - 1].p) / (wps[k + 1].t - wps[k - 1].t)
        # assembling: slow, stop at each feature (the human is careful), compliant gains
        a_speed = rng.uniform(*st.assembly_speed)
        prev = p_pre
        for i, (pf, dwell, ffz, *speed) in enumerate(pts):
            p, q = env.fixture_to_ee_pose(pf)
            seg = float(np.linalg.norm(p - prev))
            t += dur0 if i == 0 else max(0.25, seg / (speed[0] if speed else a_speed))
            ff = None
            if ffz is not None:
                # the feed-forward: the teacher pushes the part along -z of the fixture; in the project
                # convention (environment on part) that reads +z
                ff = np.concatenate([env.fixture_rot @ ffz, np.zeros(3)])
            wps.append(Waypoint(t, p, q, phase=1, ff=ff))
            if dwell > 0:
                t += dwell
                wps.append(Waypoint(t, p, q, phase=1, ff=ff))
            prev = p
        return Reference(wps), t_switch

    # ------------------------------------------------------------------ recording
    def demonstrate(self, seed: int) -> dict[str, Any]:
        """Record one demonstration; returns the arrays (see :func:`to_demonstration`)."""
        env = self.env
        rng = np.random.default_rng(seed)
        options: dict[str, Any] = {}
        env.reset(seed=seed)  # fixture pose first (goal sampling), then the start
        sp = self._start_pose(rng)
        if sp is not None:
            options["initial_pose"] = sp
            options["goal"] = (
                env.fixture_pos.copy(),
                float(np.arctan2(env.fixture_rot[1, 0], env.fixture_rot[0, 0])),
            )
            env.reset(seed=seed, options=options)
        ref, t_switch = self.plan(rng)
        dt = 1.0 / self.fps
        n_total = int(np.ceil(ref.duration / dt)) + int(0.3 * self.fps)
        n_switch = int(round(t_switch / dt))
        hand_amp = rng.uniform(*self.style.hand_force)
        hand_f = rng.uniform(0.4, 1.5)
        hand_ph = rng.uniform(0, 2 * np.pi, size=3)
        rec = _Recorder(env)
        rec.record(0, np.concatenate([env.initial_pose[0], env.initial_pose[1], np.zeros(7)]))
        clear = _Clearances(env, self.measure_robot) if self.measure_clearances else None
        hold_steps = None if self.seat_hold is None else int(round(self.seat_hold * self.fps))
        body = int(env.model.geom_bodyid[env.driver.part_geoms[0]]) if env.driver.part_geoms.size else 0
        snap = None
        info: dict[str, Any] = {}
        actions: list[np.ndarray] = []
        for k in range(1, n_total + 1):
            p, q, phase, ff = ref(k * dt)
            actions.append(np.concatenate([p, q, ff, [float(phase)]]))
        seated = 0  # consecutive seated steps (the v2 teacher's hold)
        for k in range(1, n_total + 1):
            t = k * dt
            a = actions[k - 1]
            phase = int(a[13] > 0.5)
            if k == n_switch + 1 and self.replay:
                snap = (env.snapshot(), len(rec.rows))
            if phase == 1:  # the teacher's hand pushes on the part while assembling
                w = 2 * np.pi * hand_f * t
                f = hand_amp * np.array(
                    [
                        0.15 * np.sin(w + hand_ph[0]),
                        0.15 * np.sin(w + hand_ph[1]),
                        -0.6 - 0.4 * np.sin(w + hand_ph[2]),
                    ]
                )
                env.data.xfrc_applied[body, :3] = f
            _, _, term, trunc, info = env.step(a)
            env.data.xfrc_applied[body, :] = 0.0
            rec.record(phase, a, info)
            if clear is not None and (phase == 0 or not self.replay):
                clear.measure(phase)
            seated = seated + 1 if info.get("success", False) else 0
            if term or trunc or (hold_steps is not None and seated > hold_steps):
                break
        teach_wrench = np.array([row[5] for row in rec.rows])
        teach_info = info
        if self.replay and snap is not None:
            env.restore(snap[0])
            rec.truncate(snap[1])
            seated = 0
            for a in actions[n_switch:]:
                _, _, term, trunc, info = env.step(a)
                rec.record(int(a[13] > 0.5), a, info)
                if clear is not None:
                    clear.measure(int(a[13] > 0.5))
                seated = seated + 1 if info.get("success", False) else 0
                if term or trunc or (hold_steps is not None and seated > hold_steps):
                    break
        n = len(rec.rows)
        tw = np.zeros((n, 6))
        m = min(n, teach_wrench.shape[0])
        tw[:m] = teach_wrench[:m]
        out = rec.arrays()
        out["wrench_teaching"] = tw
        sw = int(np.argmax(out["phase"] > 0)) if np.any(out["phase"] > 0) else n - 1
        out["switch_pose"] = (out["ee_position"][sw].copy(), out["ee_quaternion"][sw].copy())
        out["initial_pose"] = (out["ee_position"][0].copy(), out["ee_quaternion"][0].copy())
        out["goal_pose"] = (env.goal_pos.copy(), env.goal_quat.copy())
        out["success"] = (
            bool(info.get("success", False))
            and not bool(info.get("collided", False))
            and not bool(teach_info.get("collided", False))
        )
        out["info"] = {k: info[k] for k in ("failure_reason", "insertion_depth", "max_force", "collided")}
        out["task"] = _TASK_TEXT[self.task]
        if clear is not None:
            out["clearances"] = clear.report()
        return out


class _Clearances:
    """Smallest clearance [m] of the held part to each feature group over a demonstration, per phase
    (``env.feature_clearances()`` after every recorded step): approaching, every group; assembling, the
    features it does not touch on purpose -- the lip, the obstacles, and the pins until the board arrives
    over them (fixture x < -1 mm; afterwards its notches straddle them on purpose). The walls' lead-ins
    and sides (0.25 mm per side) and the seat are touched on purpose while assembling. Clearances up to
    the env's ``clearance_range`` (10 mm) are resolved; farther ones read as that.

    With ``robot`` (PCB v2) the approach also records ``"robot_obstacles"``: the smallest distance of the
    robot's links to the fixed obstacles (:meth:`PCBInsertionEnv.robot_clearances`), and in
    ``robot_pair`` the closest link / obstacle pair (``"link / obstacle"``; None beyond the range)."""

    def __init__(self, env: AssemblyEnv, robot: bool = False) -> None:
        self.env = env
        self.robot = robot
        self.mins: dict[str, dict[str, float]] = {"approach": {}, "assembly": {}}
        self.robot_pair: str | None = None

    def measure(self, phase: int) -> None:
        env = self.env
        if phase == 0:
            key, groups = "approach", None
        else:
            key = "assembly"
            groups = ("lip", "obstacles") + (("pins",) if float(env.part_in_fixture()[0]) < -0.001 else ())
        c = env.feature_clearances(groups)  # type: ignore[attr-defined]
        m = self.mins[key]
        for k, v in c.items():
            m[k] = min(m.get(k, math.inf), float(v))
        if self.robot and phase == 0:
            r = env.robot_clearances()  # type: ignore[attr-defined]
            if r["clearance"] < m.get("robot_obstacles", math.inf):
                m["robot_obstacles"] = float(r["clearance"])
                self.robot_pair = None if r["link"] is None else f"{r['link']} / {r['obstacle']}"

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {k: dict(v) for k, v in self.mins.items()}
        if self.robot:
            out["robot_pair"] = self.robot_pair
        return out


class _Recorder:
    """Row-wise recorder of the env state at the demo rate."""

    def __init__(self, env: AssemblyEnv) -> None:
        self.env = env
        self.rows: list[tuple] = []
        self.t0 = float(env.data.time)

    def record(self, phase: int, action: np.ndarray, info: dict[str, Any] | None = None) -> None:
        drv = self.env.driver
        p, q = drv.ee_pose()
        # the mean over the physics steps of the last env step (anti-aliased 100 Hz F/T reading)
        w = drv.wrench() if info is None else np.asarray(info["wrench_mean"], float)
        self.rows.append(
            (
                drv.joint_positions(),
                drv.joint_velocities(),
                drv.joint_torques(),
                p,
                q,
                w,
                np.asarray(action, float).copy(),
                int(phase),
            )
        )

    def truncate(self, n: int) -> None:
        del self.rows[n:]

    def arrays(self) -> dict[str, Any]:
        cols = list(zip(*self.rows, strict=True))
        n = len(self.rows)
        dt = 1.0 / self.env.cfg.policy_rate
        quat = np.array(cols[4])
        for i in range(1, n):  # hemisphere-consistent quaternions
            if float(np.dot(quat[i], quat[i - 1])) < 0:
                quat[i] = -quat[i]
        return {
            "timestamps": np.arange(n) * dt,
            "joint_positions": np.array(cols[0]),
            "joint_velocities": np.array(cols[1]),
            "joint_torques": np.array(cols[2]),
            "ee_position": np.array(cols[3]),
            "ee_quaternion": quat,
            "wrench": np.array(cols[5]),
            "action": np.array(cols[6]),
            "phase": np.array(cols[7], dtype=np.int64),
        }


def make_demo_env(
    task: str, fps: float = 100.0, task_kwargs: dict[str, Any] | None = None, **config: Any
) -> AssemblyEnv:
    """The task env configured for demonstrations: Panda, ``"pose"`` actions at ``fps``.

    :param task_kwargs: keyword arguments of the env class (e.g. ``clearance`` or ``peg``).
    :param config: :class:`TaskConfig` fields (e.g. ``randomize_goal=True``).
    """
    classes: dict[str, type[AssemblyEnv]] = {
        "pcb_insertion": PCBInsertionEnv,
        "peg_in_hole": PegInHoleEnv,
        "snap_fit": SnapFitEnv,
    }
    if task not in classes:
        raise ValueError(f"task must be one of {TASK_NAMES}, got {task!r}")
    obs = {"pcb_insertion": "default", "peg_in_hole": "hole_state", "snap_fit": "multimodal26"}[task]
    fields = {
        "policy_rate": fps,
        "action_mode": "pose",
        "max_episode_time": 40.0,
        "observation_mode": obs,
    }
    fields.update(config)
    return classes[task](config=TaskConfig(**fields), **(task_kwargs or {}))


def to_demonstration(rec: dict[str, Any]) -> Demonstration:
    """Convert :meth:`ScriptedDemonstrator.demonstrate` output into a :class:`Demonstration`."""
    return Demonstration(
        timestamps=torch.as_tensor(rec["timestamps"]),
        joint_positions=torch.as_tensor(rec["joint_positions"]),
        joint_velocities=torch.as_tensor(rec["joint_velocities"]),
        joint_torques=torch.as_tensor(rec["joint_torques"]),
        ee_position=torch.as_tensor(rec["ee_position"]),
        ee_quaternion=torch.as_tensor(rec["ee_quaternion"]),
        wrench=torch.as_tensor(rec["wrench"]),
        action=torch.as_tensor(rec["action"]),
        phase=torch.as_tensor(rec["phase"]),
        phase_names=PHASE_NAMES,
        initial_pose=Pose(torch.as_tensor(rec["initial_pose"][0]), torch.as_tensor(rec["initial_pose"][1])),
        goal_pose=Pose(torch.as_tensor(rec["goal_pose"][0]), torch.as_tensor(rec["goal_pose"][1])),
        switch_pose=Pose(torch.as_tensor(rec["switch_pose"][0]), torch.as_tensor(rec["switch_pose"][1])),
        success=bool(rec["success"]),
        task=rec["task"],
        extras={"wrench_teaching": torch.as_tensor(rec["wrench_teaching"])},
    )


def record_demonstrations(
    task: str,
    n: int,
    seed: int = 0,
    *,
    fps: float = 100.0,
    style: DemoStyle | None = None,
    replay: bool = True,
    progress: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    task_kwargs: dict[str, Any] | None = None,
    hold_after_success: bool = False,
    report: dict[str, Any] | None = None,
    approach_clearance: float | None = None,
    robot_clearance: float | None = None,
) -> DemonstrationSet:
    """Record ``n`` human-like demonstrations of a task with the Panda (see the module docstring).

    :param task: ``"pcb_insertion"``, ``"peg_in_hole"``, ``"snap_fit"`` or ``"insert_rotate"`` (seed 001's
        joint-space teacher, :func:`lfd_torch.sim.insert_rotate_teacher.record_insert_rotate_demonstrations`),
        or ``"trunk_reach"`` / ``"trunk_track"``
        (:func:`lfd_torch.sim.trunk.teacher.record_trunk_demonstrations`).
    :param n: number of demonstrations.
    :param seed: base seed; demonstration ``i`` uses ``seed + i`` (initial pose, style draws) -- where
        the task version checks the teacher's approach (PCB v1: ``approach_clearance``), a candidate
        whose approach phase (before the pre-assembly pose) comes closer than that to any feature is
        discarded, as a human would redo it, and the next seed is tried (deterministic: the accepted
        seeds are the first ``n`` of ``seed, seed + 1, ...`` that pass). PCB v2 also discards a candidate
        whose robot links come closer than ``robot_clearance`` to a fixed obstacle while approaching
        (:meth:`PCBInsertionEnv.robot_clearances`), and records a 0.5 s hold at the seat
        (``teacher_seat_hold``: the demonstration ends 0.5 s of continuous seat after the first seated step).
    :param fps: recording rate [Hz].
    :param style: :class:`DemoStyle` (default: the task version's teacher, :func:`teacher_style`).
    :param replay: replay the assembling phase for a clean wrench (seed 000 sec. 3.1).
    :param progress: show a tqdm progress bar.
    :param env_kwargs: extra :class:`TaskConfig` fields for the demo env (e.g. ``randomize_goal``).
    :param task_kwargs: env constructor arguments (e.g. ``{"clearance": 0.0004}`` for the PCB task,
        ``{"version": "v1"}`` for PCB task v1, ``{"peg": "alu30"}`` for the transfer peg).
    :param hold_after_success: keep recording the rest of the teacher's motion (the final press and
        hold) after the goal is reached; by default a demonstration ends at the first step at the goal
        (seated / inserted / latched), as the episode does.
    :param report: a dict to fill with the teacher's report where clearances are measured: ``seeds``
        (accepted), ``discarded`` (``{"seed", "feature", "clearance"}`` per discarded candidate),
        ``clearances`` (per accepted demonstration ``{"approach": {group: m}, "assembly": {...}}``,
        :meth:`PCBInsertionEnv.feature_clearances` groups; PCB v2 adds ``approach["robot_obstacles"]``
        and ``robot_pair``), ``approach_clearance`` (the limit [m]; PCB v2 also ``robot_clearance``;
        a robot discard has ``feature = "robot_obstacles"`` and its ``pair``).
    :param approach_clearance: override of the task version's approach limit [m] (a variant of the
        teacher, not the task's; only where the task measures clearances).
    :param robot_clearance: override of the task version's robot-link limit [m] (a variant of the
        teacher; only where the task checks the robot's links, PCB v2).
    :returns: a :class:`DemonstrationSet` at ``fps`` with ``robot_type="panda"``; every demonstration
        carries its ``success`` flag (failed ones are kept, not filtered).
    """
    if task in ("trunk_reach", "trunk_track"):  # seed 004's trunk: its own kinesthetic teacher
        from lfd_torch.sim.trunk.teacher import record_trunk_demonstrations

        return record_trunk_demonstrations(
            task, n, seed, fps=fps, progress=progress, env_kwargs=env_kwargs, task_kwargs=task_kwargs
        )
    if task == "insert_rotate":  # seed 001's joint-space teacher (its own module)
        from lfd_torch.sim.insert_rotate_teacher import record_insert_rotate_demonstrations

        if hold_after_success or style is not None:
            raise ValueError("the insert_rotate teacher has its own TeacherStyle and no hold_after_success")
        return record_insert_rotate_demonstrations(
            n, seed, fps=fps, progress=progress, env_kwargs=env_kwargs, task_kwargs=task_kwargs
        )
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    seat_hold = (
        PCB_VERSIONS[(task_kwargs or {}).get("version", "v0")].get("teacher_seat_hold")
        if task == "pcb_insertion" and (task_kwargs or {}).get("version", "v0") in PCB_VERSIONS
        else None
    )
    config = {"terminate_on_success": not (hold_after_success or seat_hold is not None), **(env_kwargs or {})}
    env = make_demo_env(task, fps, task_kwargs, **config)
    demo = ScriptedDemonstrator(task, env, style, fps, replay)
    if hold_after_success:
        demo.seat_hold = None  # the whole rest of the teacher's motion
    limit = getattr(env, "approach_clearance", None)
    robot_limit = getattr(env, "robot_clearance", None) if demo.measure_robot else None
    if robot_clearance is not None:
        if robot_limit is None:
            raise ValueError(
                f"robot_clearance: task {task!r} (this version) does not check the robot's links"
            )
        robot_limit = float(robot_clearance)
    if approach_clearance is not None:
        if limit is None:
            raise ValueError(f"approach_clearance: task {task!r} (this version) does not measure clearances")
        limit = float(approach_clearance)
    demos, seeds, discarded, clearances = [], [], [], []
    bar = tqdm(total=n, desc=f"demos {task}", disable=not progress, leave=False)
    s = seed
    while len(demos) < n:
        if s - seed >= 3 * n + 20:
            raise RuntimeError(
                f"record_demonstrations: {len(discarded)} of {s - seed} candidates from seed {seed} came "
                f"closer than {limit} m to a feature while approaching; only {len(demos)} of {n} accepted"
            )
        rec = demo.demonstrate(s)
        c = rec.get("clearances")
        board = {} if c is None else {k: v for k, v in c["approach"].items() if k != "robot_obstacles"}
        robot = None if c is None else c["approach"].get("robot_obstacles")
        if limit is not None and board and min(board.values()) < limit:
            feature = min(board, key=board.get)
            discarded.append({"seed": s, "feature": feature, "clearance": board[feature]})
        elif robot_limit is not None and robot is not None and robot < robot_limit:
            discarded.append(
                {"seed": s, "feature": "robot_obstacles", "clearance": robot, "pair": c["robot_pair"]}
            )
        else:
            demos.append(to_demonstration(rec))
            seeds.append(s)
            if c is not None:
                clearances.append(c)
            bar.update(1)
        s += 1
    bar.close()
    demo.env.close()
    if report is not None and demo.measure_clearances:
        report.update(seeds=seeds, discarded=discarded, clearances=clearances, approach_clearance=limit)
        if robot_limit is not None:
            report["robot_clearance"] = robot_limit
    return DemonstrationSet(demos, fps=fps, robot_type="panda")
