r"""Scripted kinesthetic teacher for the trunk, compliance measurements, and the demonstration recorder.

The teacher's hand holds the end-effector: a spring-damper between a hand pose moving along a
human-like path and the EE, applied as a force and a moment on the EE body (``xfrc_applied``,
:meth:`~lfd_torch.sim.trunk.env.TrunkEnvBase.apply_hand`):
``f = k_h (p_hand - p) - d_h v`` (clipped to ``max_force``), ``m = k_r log(q_hand q^*) - d_r w``.
The env runs in its compliance mode (seed 004 sec. 2: posture update when the chamber-force mismatch
exceeds the threshold ``T``), so the trunk follows the hand and keeps the taught posture when
released. The recorded data are the measured 6-D EE poses (and the chamber lengths) at the policy
rate.

Hand paths (:func:`hand_path`): minimum-jerk progress warped by a random speed profile (a slow start,
one hesitation of 0.2-0.5 s at 35-65 % of the way), a lateral bulge through a random via point
(3-8 cm off the straight line) and the orientation slerped with its own, lagging progress; the
duration is drawn in ``duration`` s. For tracking (experiment 2) the hand follows the cup's target
pose with a human reaction delay (0.15-0.3 s) and a small tremor.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from lfd_torch.geometry.quat_np import quat_slerp, rotation_error
from lfd_torch.sim.trunk.env import TrunkConfig, TrunkEnvBase, TrunkReachEnv, TrunkTrackEnv

__all__ = [
    "HandGains",
    "hand_path",
    "KinestheticTeacher",
    "measure_compliance",
    "posture_hold",
    "record_trunk_demonstrations",
    "TRUNK_TASKS",
    "make_teacher_env",
]

#: task name -> env class (the experiment runner's ``env.task``)
TRUNK_TASKS: dict[str, type[TrunkEnvBase]] = {"trunk_reach": TrunkReachEnv, "trunk_track": TrunkTrackEnv}


@dataclass(frozen=True)
class HandGains:
    """The teacher's grip: ``k_h`` [N/m], ``d_h`` [N s/m], ``k_r`` [N m/rad], ``d_r`` [N m s/rad],
    ``max_force`` [N]."""

    k_h: float = 200.0
    d_h: float = 8.0
    k_r: float = 2.0
    d_r: float = 0.05
    max_force: float = 12.0


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def hand_path(
    start: tuple[np.ndarray, np.ndarray],
    end: tuple[np.ndarray, np.ndarray],
    rng: np.random.Generator,
    duration: tuple[float, float] = (4.0, 5.5),
) -> tuple[float, Callable[[float], tuple[np.ndarray, np.ndarray]]]:
    """A human-like hand path from ``start`` to ``end`` poses (module docstring).

    :returns: the duration [s] and ``path(t) -> (position (3,), quaternion (4,))``.
    """
    p0, q0 = np.asarray(start[0], float), np.asarray(start[1], float)
    p1, q1 = np.asarray(end[0], float), np.asarray(end[1], float)
    T = float(rng.uniform(*duration))
    t_h = float(rng.uniform(0.35, 0.65))
    d_h = float(rng.uniform(0.2, 0.5)) / T
    d = p1 - p0
    side = np.cross(d, rng.normal(size=3))
    side /= max(np.linalg.norm(side), 1e-9)
    bulge = side * float(rng.uniform(0.03, 0.08))
    lag = float(rng.uniform(0.05, 0.2))

    def progress(t: float) -> float:
        s = t / T
        # hesitation: time stands still for d_h around t_h, the rest is stretched to fit
        if s < t_h:
            u = s
        elif s < t_h + d_h:
            u = t_h
        else:
            u = s - d_h
        return float(_min_jerk(np.asarray(u / (1 - d_h))))

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = progress(t)
        p = p0 + d * s + bulge * np.sin(np.pi * s)
        so = float(_min_jerk(np.asarray((s - lag) / (1 - lag))))
        return p, quat_slerp(q0, q1, so)

    return T, path


class KinestheticTeacher:
    """Moves the trunk's EE by hand in the compliance mode and records the demonstration.

    :param env: a trunk env built with ``compliance=True`` and ``action_mode="lengths"``.
    :param gains: :class:`HandGains`.
    """

    def __init__(self, env: TrunkEnvBase, gains: HandGains = HandGains()) -> None:
        if not env.cfg.compliance or env.cfg.action_mode != "lengths":
            raise ValueError("the teacher needs an env with compliance=True and action_mode='lengths'")
        self.env = env
        self.gains = gains

    def _grip(self) -> np.ndarray:
        env, g = self.env, self.gains
        p, q = env.ee_pose()
        v = env.ee_velocity()
        f = g.k_h * (self._target[0] - p) - g.d_h * v[:3]
        n = np.linalg.norm(f)
        if n > g.max_force:
            f *= g.max_force / n
        m = g.k_r * rotation_error(self._target[1], q) - g.d_r * v[3:]
        return np.concatenate([f, m])

    def _push(self, target: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Move the hand to ``target`` for the next env step (the grip acts at every physics step);
        returns the wrench at the start of the step."""
        self._target = (np.asarray(target[0], float), np.asarray(target[1], float))
        self.env.hold_hand(self._grip)
        return self._grip()

    def _record(self, rec: dict[str, list], hand: np.ndarray) -> None:
        env = self.env
        p, q = env.ee_pose()
        rec["t"].append(env._step * env.dt)
        rec["p"].append(p)
        rec["q"].append(q)
        rec["l"].append(env.chamber_lengths())
        rec["u"].append(env.commanded_lengths)
        rec["hand"].append(hand)

    def demonstrate_reach(self, seed: int, options: dict[str, Any] | None = None) -> dict[str, Any]:
        """One point-to-point demonstration: the hand takes the EE from the start frame to the goal
        frame along :func:`hand_path`, holds 1 s and lets go."""
        env = self.env
        rng = np.random.default_rng([seed, 40])
        env.reset(seed=seed, options=options)
        T, path = hand_path(env.start_pose, env.goal_pose, rng)
        rec: dict[str, list] = {k: [] for k in ("t", "p", "q", "l", "u", "hand")}
        self._record(rec, np.zeros(6))
        n = int(np.ceil((T + 1.0) / env.dt))
        for i in range(n):
            hand = self._push(path(min((i + 1) * env.dt, T)))
            env.step(env.commanded_lengths)
            self._record(rec, hand)
        env.release()
        return self._finish(rec, goal=env.goal_pose, start=env.start_pose)

    def demonstrate_track(self, seed: int, options: dict[str, Any] | None = None) -> dict[str, Any]:
        """One tracking demonstration: the hand keeps the EE at the moving cup's target pose with a
        reaction delay and tremor, for the cup trajectory's duration."""
        env = self.env
        assert isinstance(env, TrunkTrackEnv)
        rng = np.random.default_rng([seed, 41])
        env.reset(seed=seed, options=options)
        delay = float(rng.uniform(0.15, 0.3))
        rec: dict[str, list] = {k: [] for k in ("t", "p", "q", "l", "u", "hand")}
        cup_p, cup_q = [], []
        self._record(rec, np.zeros(6))
        c = env.cup_pose(0.0)
        cup_p.append(c[0])
        cup_q.append(c[1])
        n = len(env.cup_trajectory[0]) - 1
        tremor = np.zeros(3)
        for i in range(n):
            t = (i + 1) * env.dt
            tremor = 0.9 * tremor + 0.1 * rng.normal(scale=0.004, size=3)
            tp, tq = env.target_pose(max(0.0, t - delay))
            hand = self._push((tp + tremor, tq))
            env.step(env.commanded_lengths)
            self._record(rec, hand)
            c = env.cup_pose(t)
            cup_p.append(c[0])
            cup_q.append(c[1])
        env.release()
        out = self._finish(rec, goal=env.target_pose(), start=env.initial_pose)
        out["cup_position"] = np.asarray(cup_p)
        out["cup_quaternion"] = _continuous(np.asarray(cup_q))
        out["success"] = bool(np.mean(np.linalg.norm(out["ee_position"] - _targets(env), axis=1)) <= 0.03)
        return out

    def _finish(self, rec: dict[str, list], goal: Any, start: Any) -> dict[str, Any]:
        env = self.env
        p = np.asarray(rec["p"])
        q = _continuous(np.asarray(rec["q"]))
        pe = float(np.linalg.norm(p[-1] - goal[0]))
        oe = float(np.degrees(np.linalg.norm(rotation_error(goal[1], q[-1]))))
        return {
            "timestamps": np.asarray(rec["t"]),
            "ee_position": p,
            "ee_quaternion": q,
            "lengths": np.asarray(rec["l"]),
            "commands": np.asarray(rec["u"]),
            "hand": np.asarray(rec["hand"]),
            "initial_pose": (np.asarray(start[0]), np.asarray(start[1])),
            "goal_pose": (np.asarray(goal[0]), np.asarray(goal[1])),
            "final_position_error": pe,
            "final_orientation_error_deg": oe,
            "posture_updates": env.n_posture_updates,
            "success": pe <= 0.03 and oe <= 15.0,
        }


def _targets(env: TrunkTrackEnv) -> np.ndarray:
    t = env.cup_trajectory[0]
    return np.stack([env.target_pose(float(s))[0] for s in t])


def _continuous(q: np.ndarray) -> np.ndarray:
    q = q.copy()
    for i in range(1, len(q)):
        if q[i] @ q[i - 1] < 0:
            q[i] = -q[i]
    return q


def measure_compliance(
    env: TrunkEnvBase, lengths: np.ndarray, force: float = 1.0, settle_time: float = 3.0
) -> dict[str, float]:
    """Static compliance of the EE at the posture ``lengths`` with the chambers holding their
    commands (compliance mode off): a constant force of ``force`` N along x, y and z in turn on the
    EE body; the settled tip displacement per newton [m/N] along each axis (and its norm)."""
    out: dict[str, float] = {}
    p0, _ = env.settle(lengths, settle_time)
    for i, axis in enumerate("xyz"):
        env.settle(lengths, settle_time)
        f = np.zeros(3)
        f[i] = force
        env.apply_hand(f)
        n = int(round(settle_time / env.model.opt.timestep))
        env._physics(n)
        p, _ = env.ee_pose()
        env.release()
        out[f"compliance_{axis}"] = float((p - p0)[i] / force)
        out[f"displacement_norm_{axis}"] = float(np.linalg.norm(p - p0) / force)
    return out


def posture_hold(
    env: TrunkEnvBase,
    lengths: np.ndarray,
    force: np.ndarray,
    push_time: float = 2.0,
    after_time: float = 2.0,
) -> dict[str, float]:
    """Push the EE with ``force`` (3,) for ``push_time`` s from the settled posture ``lengths``, let
    go, and wait ``after_time`` s. With the env's compliance mode on, the taught (deformed) posture
    should hold; with it off, the trunk springs back.

    :returns: ``pushed`` (tip displacement at release from the start [m]), ``after`` (from the start
        after the wait), ``drift`` (tip motion from release to the end), ``posture_updates``.
    """
    env.reset(options={"start_lengths": lengths, "goal_lengths": lengths})
    p0, _ = env.ee_pose()
    env.apply_hand(np.asarray(force, float))
    for _ in range(int(round(push_time / env.dt))):
        env.step(env.commanded_lengths if env.cfg.action_mode == "lengths" else env.holding_action())
    p1, _ = env.ee_pose()
    env.release()
    u_release = env.commanded_lengths
    for _ in range(int(round(after_time / env.dt))):
        env.step(u_release if env.cfg.action_mode == "lengths" else env.holding_action())
    p2, _ = env.ee_pose()
    return {
        "pushed": float(np.linalg.norm(p1 - p0)),
        "after": float(np.linalg.norm(p2 - p0)),
        "drift": float(np.linalg.norm(p2 - p1)),
        "posture_updates": float(env.n_posture_updates),
    }


def make_teacher_env(task: str, fps: float, env_kwargs: dict[str, Any] | None = None) -> TrunkEnvBase:
    """The env of ``task`` set up for teaching: compliance mode, chamber-length actions at ``fps``."""
    if task not in TRUNK_TASKS:
        raise ValueError(f"trunk task must be one of {sorted(TRUNK_TASKS)}, got {task!r}")
    kw = dict(env_kwargs or {})
    randomize = bool(kw.pop("randomize_goal", True))
    cfg = TrunkConfig(policy_rate=fps, action_mode="lengths", compliance=True, max_episode_time=1e6)
    return TRUNK_TASKS[task](config=cfg, randomize_goal=randomize, **kw)


def record_trunk_demonstrations(
    task: str,
    n: int,
    seed: int = 0,
    *,
    fps: float = 50.0,
    progress: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    task_kwargs: dict[str, Any] | None = None,
    hold_after_success: bool = False,
    **_: Any,
) -> Any:
    """Record ``n`` kinesthetic demonstrations of a trunk task (the signature of
    :func:`lfd_torch.sim.record_demonstrations`, which hands trunk tasks over to this function).

    :param task: ``"trunk_reach"`` (point to point; demonstration ``i`` uses reset seed ``seed + i``,
        so its start / goal frames are drawn around the nominal ones) or ``"trunk_track"`` (a random
        cup trajectory per demonstration).
    :param env_kwargs: :class:`TrunkConfig` fields (and ``randomize_goal``).
    :param task_kwargs: more :class:`TrunkConfig` fields (the experiment's ``env.task_kwargs``).
    :param hold_after_success: unused (the trunk demonstrations always end with the hold).
    :returns: a :class:`~lfd_torch.data.DemonstrationSet` at ``fps``, ``robot_type="bha_trunk"``;
        ``joint_positions`` are the measured chamber lengths (9), ``action`` the commanded ones,
        ``initial_pose`` / ``goal_pose`` the two task frames (tracking: ``extras["cup_position"]``
        (T, 3) and ``extras["cup_quaternion"]`` (T, 4)); ``extras["hand_wrench"]`` (T, 6) the
        teacher's force and moment.
    """
    from lfd_torch.data import Demonstration, DemonstrationSet, Pose

    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    kw = {**(env_kwargs or {}), **(task_kwargs or {})}
    env = make_teacher_env(task, fps, kw)
    teacher = KinestheticTeacher(env)
    demos = []
    for i in tqdm(range(n), desc=f"demos {task}", disable=not progress, leave=False):
        rec = (
            teacher.demonstrate_reach(seed + i)
            if task == "trunk_reach"
            else teacher.demonstrate_track(seed + i)
        )
        extras = {"hand_wrench": torch.as_tensor(rec["hand"])}
        if "cup_position" in rec:
            extras["cup_position"] = torch.as_tensor(rec["cup_position"])
            extras["cup_quaternion"] = torch.as_tensor(rec["cup_quaternion"])
        demos.append(
            Demonstration(
                timestamps=torch.as_tensor(rec["timestamps"]),
                joint_positions=torch.as_tensor(rec["lengths"]),
                ee_position=torch.as_tensor(rec["ee_position"]),
                ee_quaternion=torch.as_tensor(rec["ee_quaternion"]),
                action=torch.as_tensor(rec["commands"]),
                initial_pose=Pose(
                    torch.as_tensor(rec["initial_pose"][0]), torch.as_tensor(rec["initial_pose"][1])
                ),
                goal_pose=Pose(torch.as_tensor(rec["goal_pose"][0]), torch.as_tensor(rec["goal_pose"][1])),
                success=bool(rec["success"]),
                task="move the trunk's end-effector from the start pose to the goal pose"
                if task == "trunk_reach"
                else "follow the moving cup with the trunk's end-effector",
                extras=extras,
            )
        )
    env.close()
    return DemonstrationSet(demos, fps=fps, robot_type="bha_trunk")
