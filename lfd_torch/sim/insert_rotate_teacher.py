"""A kinesthetic-like scripted teacher of the insert-and-rotate task, in joint space (seed 001 sec.
III-B: the Panda's joint 3 held fixed, the other six joints carry the 6-DoF motion).

The teacher's intended motion (the part site, i.e. the shaft tip, and the lug's yaw in the fixture
frame; :mod:`lfd_torch.sim.tasks.insert_rotate_scene`):

1. approach: from the start along a curved path (a quadratic Bezier through a lifted, laterally bent
   control point) to the **slot entry** ``(0, 0, z_top + entry_height)``, turning the lug to face the
   axial slot (yaw ``-lock_deg``);
2. insertion: straight down the axial slot to the lower band (tip at ``z = 0``);
3. rotation: the lug turned by ``lock_deg`` to the lock stop, then held.

Each segment follows a minimum-jerk time law. Every pose is turned into joints by damped least
squares with joint 3 locked at ``joint3`` (:func:`ik_joint_fixed`, continued from the previous
sample), and the joint reference is played through the env's joint impedance controller; what is
recorded is what the encoders measure (no correspondence problem, sec. III-A).

Human features (:class:`TeacherStyle`, seed 001 sec. I and Fig. 5; all draws uniform in the ranges):

* **overshoot near the fit**: the approach aims past the slot entry by ``overshoot`` (2-5 mm) along
  the approach direction plus a sideways error (+-1.5 mm), then comes back in ``realign`` (1-2)
  corrections (each leaving ``realign_residual`` (30 %) of the error), the closed-loop visual servo
  of a person at a small-clearance fit; the descent starts while the last correction is still
  ``descend_early`` (20-60 %) of its way from done, and the rotation while the descent still has
  ``rotate_early`` (0.5-1.5 mm, less than the 2 mm above the lug) to go -- a person anticipates;
* **hesitation**: the approach stalls (a creep at 3 % speed) for ``hesitation`` (0.2-0.6 s) at a
  random point, and the teacher pauses at the slot entry for ``entry_pause`` (0.2-0.5 s);
* **trembling**: low-pass filtered (``tremble_cutoff`` 4 Hz, first order) Gaussian noise on the six
  moving joints' reference, standard deviation ``tremble`` (0.4 mrad, ~0.2-0.3 mm at the tip);
* peak speeds vary per demonstration (``approach_speed`` 6-10 cm/s, ``insert_speed`` 1.5-2.5 cm/s,
  ``rotate_speed`` 25-40 deg/s).

:func:`nominal_reference` is the same motion without any human feature from the nominal start (the
collision-free reference the simulated operator of :mod:`lfd_torch.policies.corrections` uses).
A demonstration that ends in an unexpected collision (the teacher's own overshoot can clip the lead-in)
is repeated with the next draw, as a person repeats a failed demonstration; its seed is recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import torch
from tqdm.auto import tqdm

from lfd_torch.data.demonstration import Demonstration, DemonstrationSet, Pose, align_quaternion_signs
from lfd_torch.geometry.quat_np import as_quat, rotation_error
from lfd_torch.sim.robot.handles import PandaHandles
from lfd_torch.sim.robot.panda import JOINT_LOWER, JOINT_UPPER, Q_HOME
from lfd_torch.sim.tasks.base import TaskConfig, quat_from_axis_angle
from lfd_torch.sim.tasks.insert_rotate import PHASES, InsertRotateEnv

__all__ = [
    "TeacherStyle",
    "NOMINAL_STYLE",
    "ik_joint_fixed",
    "CartesianPath",
    "InsertRotateTeacher",
    "nominal_reference",
    "record_insert_rotate_demonstrations",
    "make_teacher_env",
    "TASK_TEXT",
    "FIXED_JOINT",
]

TASK_TEXT = "insert the lug into the L-shaped slot and rotate it to lock"
#: index of the joint held fixed (the Panda's joint 3, seed 001 sec. III-B)
FIXED_JOINT = 2
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TeacherStyle:
    """The teacher's human features (module docstring); ranges are ``(lo, hi)`` of uniform draws.

    :param approach_speed: peak approach speed [m/s]. :param insert_speed: peak [m/s].
    :param rotate_speed: peak [deg/s].
    :param entry_height: height of the slot entry above the receptacle's top [m].
    :param bend: sideways and upward bend of the approach curve [m] (control point offsets).
    :param overshoot: overshoot past the slot entry along the approach [m].
    :param overshoot_side: sideways error of the overshoot [m] (+-).
    :param realign: number of re-alignment moves (ints, inclusive). :param realign_residual: error
        fraction left by each re-alignment but the last.
    :param hesitation: mid-approach stall [s]. :param entry_pause: pause at the (overshot) slot entry [s].
    :param descend_early: share of the last re-alignment still to go when the descent starts.
    :param rotate_early: height [m] of the descent still to go when the rotation starts.
    :param tremble: joint reference noise standard deviation [rad]. :param tremble_cutoff: its low-pass [Hz].
    :param hold: hold at the end [s].
    :param joint3_scatter: the teacher *tries* to hold joint 3 fixed (sec. III-B): each demonstration
        holds it at ``joint3`` plus a uniform draw in +-this [rad] (fixed within the demonstration).
    """

    approach_speed: tuple[float, float] = (0.06, 0.10)
    insert_speed: tuple[float, float] = (0.015, 0.025)
    rotate_speed: tuple[float, float] = (25.0, 40.0)
    entry_height: float = 0.004
    bend: tuple[float, float] = (0.02, 0.03)
    overshoot: tuple[float, float] = (0.003, 0.008)
    overshoot_side: float = 0.003
    realign: tuple[int, int] = (1, 2)
    realign_residual: float = 0.3
    hesitation: tuple[float, float] = (0.2, 0.6)
    entry_pause: tuple[float, float] = (0.2, 0.5)
    descend_early: tuple[float, float] = (0.3, 0.9)
    rotate_early: tuple[float, float] = (0.0005, 0.0015)
    tremble: float = 4e-4
    tremble_cutoff: float = 4.0
    hold: float = 0.4
    joint3_scatter: float = 0.3


#: no human feature: the nominal, collision-free motion (mid speeds, no overshoot / pause / tremble)
NOMINAL_STYLE = TeacherStyle(
    approach_speed=(0.08, 0.08),
    insert_speed=(0.02, 0.02),
    rotate_speed=(32.0, 32.0),
    bend=(0.025, 0.025),
    overshoot=(0.0, 0.0),
    overshoot_side=0.0,
    realign=(0, 0),
    hesitation=(0.0, 0.0),
    entry_pause=(0.3, 0.3),
    descend_early=(0.0, 0.0),
    rotate_early=(0.0, 0.0),
    tremble=0.0,
    joint3_scatter=0.0,
)


def ik_joint_fixed(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pos: np.ndarray,
    quat: np.ndarray,
    q_init: np.ndarray,
    *,
    fixed: int = FIXED_JOINT,
    handles: PandaHandles | None = None,
    max_iters: int = 100,
    damping: float = 1e-4,
    pos_tol: float = 1e-6,
    rot_tol: float = 1e-5,
) -> tuple[np.ndarray, bool]:
    """Joint angles (7,) placing the EE site at ``(pos (3,), quat (4,))`` with joint ``fixed`` kept at
    ``q_init[fixed]``: damped least squares on the 6 x 6 Jacobian of the other joints.

    :param data: scratch ``MjData`` (overwritten). :returns: ``(q, converged)``.
    """
    h = handles or PandaHandles.from_model(model)
    quat = as_quat(quat, "quat")
    free = [j for j in range(7) if j != fixed]
    q = np.clip(np.asarray(q_init, float), JOINT_LOWER, JOINT_UPPER).copy()
    jac = np.zeros((6, model.nv))
    sq = np.empty(4)
    sid = h.ee_site_id
    ok = False
    for _ in range(max_iters):
        data.qpos[h.qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mju_mat2Quat(sq, data.site_xmat[sid])
        e = np.concatenate([pos - data.site_xpos[sid], rotation_error(quat, sq)])
        if np.linalg.norm(e[:3]) <= pos_tol and np.linalg.norm(e[3:]) <= rot_tol:
            ok = True
            break
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], sid)
        j = jac[:, h.dof_adr][:, free]
        dq = j.T @ np.linalg.solve(j @ j.T + damping**2 * np.eye(6), e)
        m = np.max(np.abs(dq))
        if m > 0.2:
            dq *= 0.2 / m
        q[free] = np.clip(q[free] + dq, JOINT_LOWER[free], JOINT_UPPER[free])
    return q, ok


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


@dataclass
class CartesianPath:
    """Samples of the teacher's intended motion at the recording rate.

    :ivar t: (T,) [s]. :ivar tip: (T, 3) part-site positions (fixture frame) [m]. :ivar yaw: (T,) lug
    yaw [rad]. :ivar phase: (T,) 0 approach, 1 insertion, 2 rotation (the teacher's intention).
    """

    t: np.ndarray
    tip: np.ndarray
    yaw: np.ndarray
    phase: np.ndarray


class InsertRotateTeacher:
    """Plans and records demonstrations of :class:`~lfd_torch.sim.tasks.insert_rotate.InsertRotateEnv`.

    :param env: the env (``"joint"`` actions at the recording rate to :meth:`demonstrate`; planning --
        :meth:`start_joints`, :meth:`cartesian_path`, :meth:`joint_path` -- uses only its geometry and
        works in any action mode). :param style: :class:`TeacherStyle`.
    :param joint3: the fixed joint-3 angle [rad] (default: :data:`~lfd_torch.sim.robot.panda.Q_HOME`'s, 0).
    """

    def __init__(
        self, env: InsertRotateEnv, style: TeacherStyle | None = None, joint3: float | None = None
    ) -> None:
        self.env = env
        self.style = style or TeacherStyle()
        self.joint3 = float(Q_HOME[FIXED_JOINT] if joint3 is None else joint3)
        self._scratch = mujoco.MjData(env.model)

    # ------------------------------------------------------------------ planning
    def start_joints(self, tip: np.ndarray, yaw: float, joint3: float | None = None) -> np.ndarray:
        """Joint angles (7,) with joint 3 at ``joint3`` (default :attr:`joint3`) for a part-site start
        ``tip`` / lug ``yaw``."""
        env = self.env
        p, q = env.fixture_to_ee_pose(np.asarray(tip, float), quat_from_axis_angle(_Z, yaw))
        q0 = Q_HOME.copy()
        q0[FIXED_JOINT] = self.joint3 if joint3 is None else float(joint3)
        qs, ok = ik_joint_fixed(env.model, self._scratch, p, q, q0, handles=env.driver.handles, max_iters=400)
        if not ok:
            raise RuntimeError(f"no joint-3-fixed IK solution for the start {np.round(tip, 4).tolist()}")
        return qs

    def cartesian_path(
        self, tip0: np.ndarray, yaw0: float, rng: np.random.Generator, dt: float
    ) -> CartesianPath:
        """The intended motion from ``(tip0, yaw0)`` with this teacher's human features (module docstring).

        The path is a sum of moves, each with a minimum-jerk time law: ``p(t) = p_approach(t) +
        sum_i dp_i s((t - t_i) / T_i)`` (and the same for the yaw), so that moves may overlap (the
        descent starts during the last re-alignment, the rotation before the descent ends)."""
        st, env = self.style, self.env
        b = env.bayonet
        u = lambda r: float(rng.uniform(*r))  # noqa: E731
        entry = np.array([0.0, 0.0, b.z_top + st.entry_height])
        bottom = np.zeros(3)
        yaw_slot = -math.radians(b.lock_deg)
        d = entry - tip0
        horiz = np.array([d[0], d[1], 0.0])
        hdir = horiz / max(np.linalg.norm(horiz), 1e-9)
        side = np.cross(_Z, hdir)
        ctrl = 0.5 * (tip0 + entry) + side * u(st.bend) * rng.choice([-1.0, 1.0]) + _Z * u(st.bend)
        # approach: Bezier to the (overshot) entry, min-jerk progress with a stall
        over = np.zeros(3)
        if st.overshoot[1] > 0:
            over = hdir * u(st.overshoot) + side * rng.uniform(-st.overshoot_side, st.overshoot_side)
        target = entry + over
        length = np.linalg.norm(ctrl - tip0) + np.linalg.norm(target - ctrl)
        t_app = length / u(st.approach_speed) * 1.875  # a min-jerk's peak speed is 1.875 x its mean
        hes = u(st.hesitation)
        t_h = rng.uniform(0.3, 0.7) * t_app
        t_app_end = t_app + hes
        # moves after the approach: (start time, duration, dp (3,), dyaw)
        moves: list[tuple[float, float, np.ndarray, float]] = []
        t_now = t_app_end + u(st.entry_pause)
        err = over.copy()
        n_re = int(rng.integers(st.realign[0], st.realign[1] + 1)) if np.linalg.norm(over) > 0 else 0
        last = (t_now, 0.0)
        for r in range(n_re):
            new_err = np.zeros(3) if r == n_re - 1 else err * st.realign_residual * rng.uniform(-1, 1)
            dur = rng.uniform(0.3, 0.5)
            moves.append((t_now, dur, new_err - err, 0.0))
            last = (t_now, dur)
            t_now += dur
            err = new_err
        # the descent starts before the last re-alignment ends (by a share of it)
        t_desc = last[0] + (1.0 - u(st.descend_early)) * last[1] if n_re else t_now
        h_desc = entry[2] - bottom[2]
        dur_desc = h_desc / u(st.insert_speed) * 1.875
        moves.append((t_desc, dur_desc, bottom - entry, 0.0))
        # the rotation starts when the descent has rotate_early [m] left
        left = u(st.rotate_early) / h_desc
        s_grid = np.linspace(0.0, 1.0, 2001)
        frac = float(s_grid[np.searchsorted(_min_jerk(s_grid), 1.0 - left)]) if left > 0 else 1.0
        t_rot = t_desc + frac * dur_desc
        dur_rot = b.lock_deg / u(st.rotate_speed) * 1.875
        moves.append((t_rot, dur_rot, np.zeros(3), -yaw_slot))
        t_end = max(t_desc + dur_desc, t_rot + dur_rot) + st.hold
        ts = np.arange(0.0, t_end + 0.5 * dt, dt)
        # approach part (progress frozen to a 3 % creep during the stall)
        pt = np.where(ts < t_h, ts, np.where(ts < t_h + hes, t_h + 0.03 * (ts - t_h), ts - 0.97 * hes))
        s = _min_jerk(pt / t_app)[:, None]
        tips = (1 - s) ** 2 * tip0 + 2 * (1 - s) * s * ctrl + s**2 * target
        yaws = yaw0 + (yaw_slot - yaw0) * s[:, 0]
        for t0, dur, dp, dy in moves:
            sm = _min_jerk((ts - t0) / dur)
            tips = tips + sm[:, None] * dp
            yaws = yaws + sm * dy
        phase = np.where(ts < t_desc, 0, np.where(ts < t_rot, 1, 2))
        return CartesianPath(ts, tips, yaws, phase.astype(np.int64))

    def joint_path(self, path: CartesianPath, q_start: np.ndarray) -> np.ndarray:
        """Joint angles (T, 7) of ``path`` (joint 3 fixed at ``q_start``'s value), IK continued per sample.

        :raises RuntimeError: a sample without an IK solution (names it)."""
        env = self.env
        out = np.empty((len(path.t), 7))
        q = np.asarray(q_start, float).copy()
        for k in range(len(path.t)):
            p, quat = env.fixture_to_ee_pose(path.tip[k], quat_from_axis_angle(_Z, float(path.yaw[k])))
            q, ok = ik_joint_fixed(env.model, self._scratch, p, quat, q, handles=env.driver.handles)
            if not ok:
                raise RuntimeError(
                    f"joint-3-fixed IK failed at sample {k} (tip {np.round(path.tip[k], 4).tolist()})"
                )
            out[k] = q
        return out

    def tremble(self, n: int, rng: np.random.Generator, dt: float) -> np.ndarray:
        """(n, 7) low-pass filtered joint noise (joint 3 untouched), std :attr:`TeacherStyle.tremble`."""
        st = self.style
        if st.tremble <= 0:
            return np.zeros((n, 7))
        a = 1.0 - math.exp(-2 * math.pi * st.tremble_cutoff * dt)
        # the stationary std of y <- y + a (w - y) is std(w) sqrt(a / (2 - a))
        w = rng.normal(0.0, st.tremble / math.sqrt(a / (2 - a)), (n, 7))
        y = np.zeros((n, 7))
        acc = np.zeros(7)
        for k in range(n):
            acc += a * (w[k] - acc)
            y[k] = acc
        y[:, FIXED_JOINT] = 0.0
        return y

    # ------------------------------------------------------------------ recording
    def demonstrate(self, seed: int) -> dict[str, Any]:
        """One demonstration from the env's start distribution (reset seed ``seed``): the joint
        reference is played through the joint impedance controller and the measured states recorded."""
        env = self.env
        if env.cfg.action_mode != "joint":
            raise ValueError(f"the teacher needs the env's 'joint' action mode, got {env.cfg.action_mode!r}")
        rng = np.random.default_rng(seed)
        env.reset(seed=int(seed))
        tip0 = env.part_in_fixture().copy()
        yaw0 = env.lug_angle()
        q0 = self.start_joints(tip0, yaw0, self.joint3 + rng.uniform(-1.0, 1.0) * self.style.joint3_scatter)
        obs, info = env.reset(seed=int(seed), options={"initial_joints": q0})
        dt = env.dt
        path = self.cartesian_path(tip0, yaw0, rng, dt)
        q_ref = self.joint_path(path, q0)
        q_ref = np.clip(q_ref + self.tremble(len(q_ref), rng, dt), JOINT_LOWER, JOINT_UPPER)
        rec: dict[str, list] = {k: [] for k in ("q", "qd", "tau", "p", "quat", "w", "a", "phase", "t")}

        def log(action: np.ndarray, info: dict) -> None:
            d = env.driver
            p, quat = d.ee_pose()
            rec["q"].append(d.joint_positions())
            rec["qd"].append(d.joint_velocities())
            rec["tau"].append(d.joint_torques())
            rec["p"].append(p)
            rec["quat"].append(quat)
            rec["w"].append(np.asarray(info["wrench_mean"], float))
            rec["a"].append(np.asarray(action, float))
            rec["phase"].append(PHASES.index(info["phase"]))
            rec["t"].append(float(info["time"]))

        init = env.driver.ee_pose()
        for k in range(len(q_ref)):
            a = q_ref[k]
            log(a, info)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        log(q_ref[min(k + 1, len(q_ref) - 1)], info)
        success = bool(info["success"]) and info["failure_reason"] == "none"
        t = np.asarray(rec["t"]) - rec["t"][0]
        quats = np.asarray(rec["quat"])
        goal_p, goal_q = env.goal_pos.copy(), env.goal_quat.copy()
        return {
            "timestamps": t,
            "joint_positions": np.asarray(rec["q"]),
            "joint_velocities": np.asarray(rec["qd"]),
            "joint_torques": np.asarray(rec["tau"]),
            "ee_position": np.asarray(rec["p"]),
            "ee_quaternion": quats,
            "wrench": np.asarray(rec["w"]),
            "action": np.asarray(rec["a"]),
            "phase": np.asarray(rec["phase"], dtype=np.int64),
            "initial_pose": (init[0], init[1]),
            "goal_pose": (goal_p, goal_q),
            "success": success,
            "failure_reason": info["failure_reason"],
            "first_collision": info["first_collision"],
            "seed": int(seed),
        }


def _to_demonstration(rec: dict[str, Any]) -> Demonstration:
    q = align_quaternion_signs(torch.as_tensor(rec["ee_quaternion"]))
    return Demonstration(
        timestamps=torch.as_tensor(rec["timestamps"]),
        joint_positions=torch.as_tensor(rec["joint_positions"]),
        joint_velocities=torch.as_tensor(rec["joint_velocities"]),
        joint_torques=torch.as_tensor(rec["joint_torques"]),
        ee_position=torch.as_tensor(rec["ee_position"]),
        ee_quaternion=q,
        wrench=torch.as_tensor(rec["wrench"]),
        action=torch.as_tensor(rec["action"]),
        phase=torch.as_tensor(rec["phase"]),
        phase_names=PHASES,
        initial_pose=Pose(torch.as_tensor(rec["initial_pose"][0]), torch.as_tensor(rec["initial_pose"][1])),
        goal_pose=Pose(torch.as_tensor(rec["goal_pose"][0]), torch.as_tensor(rec["goal_pose"][1])),
        success=bool(rec["success"]),
        task=TASK_TEXT,
    )


def make_teacher_env(
    fps: float = 50.0, task_kwargs: dict[str, Any] | None = None, **config: Any
) -> InsertRotateEnv:
    """The env the teacher records in: ``"joint"`` actions at ``fps``, 40 s limit, the episode kept
    running at the goal (the teacher turns the lug on to the stop and holds it; the demonstration
    ends with its motion)."""
    fields = {
        "policy_rate": fps,
        "action_mode": "joint",
        "max_episode_time": 40.0,
        "terminate_on_success": False,
        **config,
    }
    return InsertRotateEnv(config=TaskConfig(**fields), **(task_kwargs or {}))


def record_insert_rotate_demonstrations(
    n: int,
    seed: int = 0,
    *,
    fps: float = 50.0,
    style: TeacherStyle | None = None,
    progress: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    task_kwargs: dict[str, Any] | None = None,
    max_attempts: int = 5,
) -> DemonstrationSet:
    """``n`` demonstrations (module docstring); demonstration ``i`` draws from seed ``seed + i``, a
    failed attempt is repeated with seed ``seed + i + 100_000 * attempt`` (at most ``max_attempts``).

    :param env_kwargs: :class:`~lfd_torch.sim.tasks.base.TaskConfig` fields (``randomize_goal`` must
        be False).
    :raises RuntimeError: a demonstration failed ``max_attempts`` times.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    cfg = dict(env_kwargs or {})
    if cfg.pop("randomize_goal", False):
        raise ValueError(
            "the insert-and-rotate teacher demonstrates at the nominal receptacle (randomize_goal=False)"
        )
    env = make_teacher_env(fps, task_kwargs, **cfg)
    teacher = InsertRotateTeacher(env, style)
    demos = []
    for i in tqdm(range(n), desc="demos insert_rotate", disable=not progress, leave=False):
        for attempt in range(max_attempts):
            rec = teacher.demonstrate(seed + i + 100_000 * attempt)
            if rec["success"]:
                break
        else:
            raise RuntimeError(
                f"demonstration {i} failed {max_attempts} times "
                f"(last: {rec['failure_reason']}, {rec['first_collision']})"
            )
        demos.append(_to_demonstration(rec))
    env.close()
    return DemonstrationSet(demos, fps=fps, robot_type="panda")


def nominal_reference(env: InsertRotateEnv, joint3: float | None = None) -> dict[str, np.ndarray]:
    """The teacher's motion without human features from the centre of the start distribution
    (:data:`NOMINAL_STYLE`), at the env's rate.

    :returns: ``t`` (T,), ``tip`` (T, 3) part site in the fixture frame, ``yaw`` (T,), ``phase`` (T,),
        ``joints`` (T, 7) (joint 3 fixed).
    """
    if not hasattr(env, "fixture_pos"):
        env.reset(seed=0)  # the env's frames exist after a first reset
    teacher = InsertRotateTeacher(env, NOMINAL_STYLE, joint3)
    tip0 = env.start_center.copy()
    yaw0 = -math.radians(env.bayonet.lock_deg)
    q0 = teacher.start_joints(tip0, yaw0)
    path = teacher.cartesian_path(tip0, yaw0, np.random.default_rng(0), env.dt)
    return {
        "t": path.t,
        "tip": path.tip,
        "yaw": path.yaw,
        "phase": path.phase,
        "joints": teacher.joint_path(path, q0),
    }
