r"""Gymnasium envs of the BHA-like trunk (:mod:`lfd_torch.sim.trunk.model`): reaching and tracking.

* ``lfd_torch/TrunkReach-v0`` (:class:`TrunkReachEnv`): seed 004's experiment 1, point to point from
  a start pose to a goal pose (two fixed task frames). ``reset(options={"start_lengths": (9,),
  "goal_pose": ((x, y, z), (w, x, y, z))})``; without options both are drawn around the nominal
  start / goal postures (:data:`NOMINAL_START`, :data:`NOMINAL_GOAL`), each perturbed in its
  constant-curvature parameters (``frame_noise``). The goal is the equilibrium pose of the trunk for
  drawn actuated lengths (so it is reachable). Success: the EE within ``position_tolerance`` and
  ``orientation_tolerance_deg`` of the goal when the episode ends; ``info["failure_reason"]`` is
  ``"goal_not_reached"`` while it is not (after the first step), ``"physics_instability"`` or
  ``"timeout"`` (time limit outside the tolerance) otherwise.
* ``lfd_torch/TrunkTrack-v0`` (:class:`TrunkTrackEnv`): seed 004's experiment 2, the EE follows a
  moving cup (a mocap body). The cup's pose trajectory is the equilibrium-free pose of the trunk tip
  under a random smooth actuation, shifted by ``cup_offset`` along the tip axis, so the EE target
  ``cup pose (+) (-cup_offset)`` is reachable; ``reset(options={"cup_seed": int})`` fixes the
  trajectory. Success: mean position tracking error so far below ``tracking_tolerance``
  (``info["failure_reason"]`` ``"tracking_error"`` otherwise).

Rates: physics at ``TrunkSpec.timestep`` (2 ms, 500 Hz); the policy and the task-space controller at
``policy_rate`` (50 Hz by default): one :meth:`step` is ``round(1 / (policy_rate * timestep))``
physics steps with the chamber commands held.

Action modes:

* ``"pose"`` (default): 13-d ``[p_d (3), q_d (4, w x y z), v_d (3), w_d (3)]`` -- a desired EE pose
  and its velocity (feed-forward). The task-space controller (:meth:`TrunkEnvBase.pose_jacobian`)
  integrates ``u += J^# (V_d + K e) / policy_rate`` on the commanded chamber lengths ``u``, with
  ``e = [p_d - p, log(q_d q^*)]`` on the *measured* pose, ``J`` the Jacobian of the tip pose w.r.t.
  ``u`` at the static equilibrium (implicit function theorem, no extra simulation), ``J^#`` a damped,
  orientation-weighted pseudo-inverse and a null-space pull of ``u`` towards the rest lengths.
* ``"lengths"``: 9 commanded chamber lengths (clipped to ``TrunkSpec.length_range``).

Kinesthetic teaching (seed 004 sec. 2): :meth:`TrunkEnvBase.apply_hand` puts a force / moment on the
EE body (``xfrc_applied``); with ``compliance=True`` every env step compares the chamber forces
``f = kp (u - l)`` with the forces the equilibrium model predicts for the current posture,
``f_hat = argmin_f |J_t^T f - (qfrc_bias - qfrc_spring)|`` (gravity and springs balanced by the
chambers alone), and when ``max_i |f_i - f_hat_i| > compliance_threshold`` the posture is updated to
the deformed one: ``u = l + f_hat / kp``, so the chambers hold the new posture without the hand.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from lfd_torch.geometry.quat_np import as_quat, as_vector, rotation_error
from lfd_torch.sim.trunk.model import (
    CHAMBER_ANGLES,
    EE_BODY,
    EE_SITE,
    TrunkSpec,
    build_trunk_model,
)

__all__ = [
    "TrunkConfig",
    "TrunkEnvBase",
    "TrunkReachEnv",
    "TrunkTrackEnv",
    "TrunkDriver",
    "cc_lengths",
    "NOMINAL_START",
    "NOMINAL_GOAL",
]


def cc_lengths(params: np.ndarray, spec: TrunkSpec | None = None) -> np.ndarray:
    """Chamber lengths (9,) of constant-curvature segment parameters ``(L, theta, phi)`` x 3, (3, 3):
    ``l_i = L - theta d_s cos(alpha_i - phi)`` (inverse of ``segment_cc_parameters``), clipped to the
    actuated range; ``spec`` default: :class:`TrunkSpec` ()."""
    spec = spec or TrunkSpec()
    p = np.asarray(params, float).reshape(3, 3)
    out = [p[s, 0] - p[s, 1] * spec.radii[s] * np.cos(CHAMBER_ANGLES - p[s, 2]) for s in range(3)]
    return np.clip(np.concatenate(out), *spec.length_range)


#: constant-curvature parameters (L [m], theta [rad], phi [rad]) per segment of the nominal postures
NOMINAL_START = np.array([[0.20, 0.45, 0.0], [0.20, 0.35, 0.3], [0.20, 0.35, 0.6]])
NOMINAL_GOAL = np.array([[0.21, 0.45, 2.1], [0.20, 0.45, 2.4], [0.19, 0.5, 1.8]])


@dataclass(frozen=True)
class TrunkConfig:
    """Options of the trunk envs (all values; ``replace`` to change).

    :ivar policy_rate: policy and task-space controller rate [Hz].
    :ivar max_episode_time: time limit [s] (``truncated``, failure ``timeout``).
    :ivar action_mode: ``"pose"`` or ``"lengths"`` (module docstring).
    :ivar position_gain: task-space controller gain K on the position error [1/s].
    :ivar orientation_gain: K on the orientation error [1/s].
    :ivar orientation_weight: metres per radian in the pseudo-inverse's task weighting.
    :ivar damping: damping lambda of the pseudo-inverse. :ivar null_gain: null-space pull [1/s].
    :ivar max_length_step: largest change of a commanded length per controller step [m]; chambers
        at a limit that the step would push further out are left out of the pseudo-inverse.
    :ivar compliance: run the compliance mode (kinesthetic teaching).
    :ivar compliance_threshold: T of seed 004 sec. 2 [N] (chamber-force mismatch).
    :ivar position_tolerance: [m] and :ivar orientation_tolerance_deg: [deg] of reach success.
    :ivar tracking_tolerance: mean position tracking error of track success [m].
    :ivar frame_noise: (dL [m], dtheta [rad], dphi [rad]) half-ranges of the drawn start / goal
        postures around the nominal ones.
    :ivar settle_time: simulated time to settle a posture at reset [s].
    :ivar cup_offset: the cup sits this far along the EE axis beyond the EE target [m].
    :ivar track_duration: length of a cup trajectory [s].
    :ivar force_limit: accepted for the experiment runner; the trunk has no contacts, so it only
        bounds the hand force of :meth:`TrunkEnvBase.apply_hand` [N].
    """

    policy_rate: float = 50.0
    max_episode_time: float = 20.0
    action_mode: str = "pose"
    position_gain: float = 3.0
    orientation_gain: float = 3.0
    orientation_weight: float = 0.1
    damping: float = 0.02
    null_gain: float = 0.5
    max_length_step: float = 0.004
    compliance: bool = False
    compliance_threshold: float = 0.5
    position_tolerance: float = 0.01
    orientation_tolerance_deg: float = 5.0
    tracking_tolerance: float = 0.02
    frame_noise: tuple[float, float, float] = (0.01, 0.12, 0.35)
    settle_time: float = 2.0
    cup_offset: float = 0.05
    track_duration: float = 10.0
    force_limit: float = 60.0

    def __post_init__(self) -> None:
        if self.action_mode not in ("pose", "lengths"):
            raise ValueError(f"TrunkConfig.action_mode must be 'pose' or 'lengths', got {self.action_mode!r}")
        for name in ("policy_rate", "max_episode_time", "compliance_threshold", "settle_time", "force_limit"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TrunkConfig.{name} must be > 0, got {getattr(self, name)!r}")


class TrunkDriver:
    """What the experiment runner reads from a task env: the measured EE pose."""

    def __init__(self, env: TrunkEnvBase) -> None:
        self._env = env

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self._env.ee_pose()


class TrunkEnvBase(gym.Env, abc.ABC):
    """Shared machinery of the trunk envs (module docstring)."""

    metadata = {"render_modes": []}
    task = "trunk"

    def __init__(
        self,
        config: TrunkConfig | None = None,
        spec: TrunkSpec | None = None,
        *,
        robot: str = "trunk",
        abort_on_collision: bool = False,
        randomize_goal: bool = True,
        **overrides: Any,
    ) -> None:
        """:param config: :class:`TrunkConfig`; keyword ``overrides`` replace its fields (the caller's
        config is not changed). :param spec: :class:`TrunkSpec` of the model.
        :param robot: must be ``"trunk"`` (the experiment runner passes it).
        :param abort_on_collision: accepted for the runner; the trunk has no contacts.
        :param randomize_goal: draw the start / goal (reach) or cup trajectory (track) at a reset
            without options; False keeps the nominal ones."""
        if robot != "trunk":
            raise ValueError(f"the trunk envs have robot='trunk', got robot={robot!r}")
        cfg = config or TrunkConfig()
        fields = set(TrunkConfig.__dataclass_fields__)
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise TypeError(f"unknown trunk env option(s) {unknown}; known: {sorted(fields)}")
        self.cfg = replace(cfg, **overrides)
        self.trunk_spec = spec or TrunkSpec()
        self.randomize_goal = bool(randomize_goal)
        self.model_ = build_trunk_model(self.trunk_spec, with_cup=True)
        self.data_ = mujoco.MjData(self.model_)
        m = self.model_
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)
        self._ee_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, EE_BODY)
        self._cup_mocap = int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "cup")])
        self.n_sub = max(1, int(round(1.0 / (self.cfg.policy_rate * m.opt.timestep))))
        # joint-space stiffness of the springs (dof order): ball 3 dofs, slide 1 dof
        k = np.zeros(m.nv)
        for j in range(m.njnt):
            adr = m.jnt_dofadr[j]
            n = 3 if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1
            k[adr : adr + n] = m.jnt_stiffness[j]
        self._K = np.diag(k)
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._hand = np.zeros(6)
        self._hand_fn: Callable[[], np.ndarray] | None = None
        self.driver = TrunkDriver(self)
        self._u = self.trunk_spec.rest_lengths.copy()
        self._step = 0
        self._ready = False
        self.n_posture_updates = 0
        self.action_space = self._make_action_space()
        n_obs = self._obs_size()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)

    # ---------------------------------------------------------------- gym plumbing
    @property
    def unwrapped(self) -> TrunkEnvBase:  # type: ignore[override]
        return self

    @property
    def model(self) -> mujoco.MjModel:
        return self.model_

    @property
    def data(self) -> mujoco.MjData:
        return self.data_

    @property
    def dt(self) -> float:
        """Policy step [s]."""
        return self.n_sub * float(self.model_.opt.timestep)

    def _make_action_space(self) -> gym.spaces.Box:
        if self.cfg.action_mode == "lengths":
            lo, hi = self.trunk_spec.length_range
            return gym.spaces.Box(lo, hi, (9,), np.float64)
        return gym.spaces.Box(-np.inf, np.inf, (13,), np.float64)

    def _obs_size(self) -> int:
        return 3 + 4 + 3 + 3 + 9 + 7

    # ---------------------------------------------------------------- measurements
    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured EE pose: position (3,), quaternion (4,) (w, x, y, z, hemisphere w >= 0)."""
        d = self.data_
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, d.site_xmat[self._site])
        return d.site_xpos[self._site].copy(), (q if q[0] >= 0 else -q)

    def ee_velocity(self) -> np.ndarray:
        """(6,) EE linear and angular velocity, world axes."""
        v = np.zeros(6)
        mujoco.mj_objectVelocity(self.model_, self.data_, mujoco.mjtObj.mjOBJ_SITE, self._site, v, 0)
        return np.concatenate([v[3:], v[:3]])

    def chamber_lengths(self) -> np.ndarray:
        """(9,) measured chamber (tendon) lengths."""
        return self.data_.ten_length.copy()

    @property
    def commanded_lengths(self) -> np.ndarray:
        return self._u.copy()

    def chamber_forces(self) -> np.ndarray:
        """(9,) static chamber forces ``kp (u - l)`` [N]."""
        return self.trunk_spec.kp * (self._u - self.data_.ten_length)

    def predicted_forces(self) -> np.ndarray:
        """(9,) chamber forces the equilibrium model predicts for the current posture (module docstring)."""
        d = self.data_
        g = d.qfrc_bias - d.qfrc_spring
        f, *_ = np.linalg.lstsq(d.ten_J.T, g, rcond=None)
        return f

    def pose_jacobian(self) -> np.ndarray:
        r"""(6, 9) Jacobian of the EE pose ``[p, rotation vector]`` w.r.t. the commanded lengths at the
        static equilibrium of the current posture, without simulating.

        Equilibrium: ``-K q + J_t^T kp (u - l(q)) + g(q) = 0`` (springs ``K``, tendon Jacobian
        ``J_t = dl/dq``, gravity ``g``). The implicit function theorem gives
        ``dq/du = (K + kp J_t^T J_t)^{-1} J_t^T kp`` (the gravity and moment-arm curvature terms are
        neglected: the controller closes the loop on the measured pose), and
        ``d[p, r]/du = J_site dq/du`` from ``mj_jacSite``.
        """
        m, d = self.model_, self.data_
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self._site)
        Jt = d.ten_J
        H = self._K + self.trunk_spec.kp * Jt.T @ Jt
        dq_du = np.linalg.solve(H, self.trunk_spec.kp * Jt.T)
        return np.vstack([self._jacp, self._jacr]) @ dq_du

    # ---------------------------------------------------------------- teaching
    def apply_hand(self, force: np.ndarray, torque: np.ndarray | None = None) -> None:
        """A hand's force (3,) [N] and moment (3,) [N m] on the EE body (world axes), held until
        changed; the force is clipped to ``cfg.force_limit``."""
        f = as_vector(force, 3, "force")
        n = np.linalg.norm(f)
        if n > self.cfg.force_limit:
            f = f * (self.cfg.force_limit / n)
        t = np.zeros(3) if torque is None else as_vector(torque, 3, "torque")
        self._hand = np.concatenate([f, t])

    def hold_hand(self, wrench_fn: Callable[[], np.ndarray] | None) -> None:
        """A hand whose wrench ``wrench_fn() -> (6,)`` [f (N), m (N m)] on the EE body is evaluated at
        every physics step (a spring-damper grip stays stable at any gain that way); None lets go.
        The force is clipped to ``cfg.force_limit``."""
        self._hand_fn = wrench_fn
        if wrench_fn is None:
            self._hand = np.zeros(6)

    def release(self) -> None:
        """Take the hand off."""
        self._hand = np.zeros(6)
        self._hand_fn = None

    def _compliance(self) -> bool:
        f_hat = self.predicted_forces()
        if np.max(np.abs(self.chamber_forces() - f_hat)) > self.cfg.compliance_threshold:
            lo, hi = self.trunk_spec.length_range
            self._u = np.clip(self.data_.ten_length + f_hat / self.trunk_spec.kp, lo, hi)
            self.n_posture_updates += 1
            return True
        return False

    # ---------------------------------------------------------------- control
    def _pose_control(self, a: np.ndarray) -> None:
        a = np.asarray(a, float)
        if a.shape != (13,) or not np.isfinite(a).all():
            raise ValueError(
                f"a 'pose' action must be a finite (13,) array [p, q, v, w], got shape {a.shape}"
            )
        p_d, q_d = a[:3], as_quat(a[3:7], "action quaternion")
        p, q = self.ee_pose()
        c = self.cfg
        e = np.concatenate([c.position_gain * (p_d - p), c.orientation_gain * rotation_error(q_d, q)])
        v = a[7:13] + e
        J = self.pose_jacobian()
        W = np.diag([1.0, 1.0, 1.0] + [c.orientation_weight] * 3)
        lo, hi = self.trunk_spec.length_range
        u = self._u
        free = np.ones(9, bool)
        for _ in range(3):  # drop the chambers at a limit that the step would push further out
            Jw = (W @ J) * free
            A = Jw @ Jw.T + c.damping**2 * np.eye(6)
            Jpinv = Jw.T @ np.linalg.solve(A, np.eye(6))
            du = Jpinv @ (W @ v)
            du += (np.eye(9) - Jpinv @ Jw) @ (c.null_gain * (self.trunk_spec.rest_lengths - u)) * free
            out = ((u <= lo + 1e-9) & (du < 0)) | ((u >= hi - 1e-9) & (du > 0))
            if not (out & free).any():
                break
            free &= ~out
        step = du * self.dt
        n = np.abs(step).max()
        if n > c.max_length_step:
            step *= c.max_length_step / n
        self._u = np.clip(u + step, lo, hi)

    def _physics(self, n: int) -> bool:
        d = self.data_
        d.ctrl[:] = self._u
        d.xfrc_applied[self._ee_body] = self._hand
        for _ in range(n):
            self._before_physics_step()
            if self._hand_fn is not None:
                w = np.asarray(self._hand_fn(), float)
                f = np.linalg.norm(w[:3])
                if f > self.cfg.force_limit:
                    w[:3] *= self.cfg.force_limit / f
                self._hand = w
                d.xfrc_applied[self._ee_body] = w
            mujoco.mj_step(self.model_, d)
        ok = bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and np.abs(d.qvel).max() < 1e3)
        if ok:
            mujoco.mj_forward(self.model_, d)  # quantities of the state after the last step
        return ok

    def _before_physics_step(self) -> None:
        """Per physics step hook (no-op; the tracking env moves its cup once per policy step)."""

    def settle(self, lengths: np.ndarray, time_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Put the trunk straight, command ``lengths`` and simulate ``settle_time``; the EE pose after it.
        Resets the data (not a step of the episode)."""
        u = np.clip(as_vector(lengths, 9, "lengths"), *self.trunk_spec.length_range)
        mujoco.mj_resetData(self.model_, self.data_)
        self._u = u.copy()
        self._hand = np.zeros(6)
        n = int(round((time_s or self.cfg.settle_time) / self.model_.opt.timestep))
        self._physics(n)
        return self.ee_pose()

    def equilibrium_pose(self, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EE pose of the settled posture for ``lengths``, leaving the env's state as it was."""
        state = self._save()
        try:
            return self.settle(lengths)
        finally:
            self._load(state)

    def _save(self) -> dict[str, Any]:
        d = self.data_
        return {
            "qpos": d.qpos.copy(),
            "qvel": d.qvel.copy(),
            "act": d.act.copy(),
            "time": d.time,
            "u": self._u.copy(),
            "hand": self._hand.copy(),
            "mocap_pos": d.mocap_pos.copy(),
            "mocap_quat": d.mocap_quat.copy(),
        }

    def _load(self, s: dict[str, Any]) -> None:
        d = self.data_
        d.qpos[:], d.qvel[:], d.act[:] = s["qpos"], s["qvel"], s["act"]
        d.time = s["time"]
        self._u, self._hand = s["u"].copy(), s["hand"].copy()
        d.mocap_pos[:], d.mocap_quat[:] = s["mocap_pos"], s["mocap_quat"]
        d.ctrl[:] = self._u
        mujoco.mj_forward(self.model_, d)

    def draw_lengths(self, nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Chamber lengths of a posture drawn around ``nominal`` CC parameters (3, 3) (``frame_noise``)."""
        noise = np.asarray(self.cfg.frame_noise, float)
        params = np.asarray(nominal, float) + rng.uniform(-1, 1, size=(3, 3)) * noise
        return cc_lengths(params, self.trunk_spec)

    # ---------------------------------------------------------------- episode
    @abc.abstractmethod
    def _target(self) -> tuple[np.ndarray, np.ndarray]:
        """The current target pose: position (3,), quaternion (4,)."""

    def _goal_obs(self) -> np.ndarray:
        p, q = self._target()
        return np.concatenate([p, q])

    def _obs(self) -> np.ndarray:
        p, q = self.ee_pose()
        return np.concatenate([p, q, self.ee_velocity(), self.chamber_lengths(), self._goal_obs()])

    def _errors(self) -> tuple[float, float]:
        p, q = self.ee_pose()
        pt, qt = self._target()
        return float(np.linalg.norm(p - pt)), float(np.degrees(np.linalg.norm(rotation_error(qt, q))))

    def _info(self, failure: str = "none") -> dict[str, Any]:
        pe, oe = self._errors()
        success = self._is_success(pe, oe) and failure == "none"
        if failure == "none" and not success and self._step > 0:
            failure = "goal_not_reached"
        return {
            "success": success,
            "failure_reason": failure,
            "collided": False,
            "time": self._step * self.dt,
            "max_force": float(np.linalg.norm(self._hand[:3])),
            "position_error": pe,
            "orientation_error_deg": oe,
            "posture_updates": self.n_posture_updates,
        }

    @abc.abstractmethod
    def _is_success(self, pe: float, oe: float) -> bool:
        """Success from the position error ``pe`` [m] and orientation error ``oe`` [deg]."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._ready = False
        self._step = 0
        self.n_posture_updates = 0
        self._reset_task(dict(options or {}))
        self._ready = True
        return self._obs(), self._info()

    @abc.abstractmethod
    def _reset_task(self, options: dict[str, Any]) -> None:
        """The task's part of :meth:`reset` (start posture, target or object trajectory)."""

    def step(self, action: np.ndarray):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        if self.cfg.action_mode == "pose":
            self._pose_control(action)
        else:
            a = np.asarray(action, float)
            if a.shape != (9,) or not np.isfinite(a).all():
                raise ValueError(f"a 'lengths' action must be a finite (9,) array, got shape {a.shape}")
            self._u = np.clip(a, *self.trunk_spec.length_range)
        ok = self._physics(self.n_sub)
        self._step += 1
        if ok and self.cfg.compliance:
            self._compliance()
        failure = "none" if ok else "physics_instability"
        truncated = ok and self._step * self.dt >= self.cfg.max_episode_time - 1e-9
        if truncated:
            failure = "timeout" if not self._is_success(*self._errors()) else "none"
        info = self._info(failure)
        self._after_step(info)
        return self._obs(), 0.0, not ok, bool(truncated), info

    def _after_step(self, info: dict[str, Any]) -> None:
        """Hook for task bookkeeping after each step."""

    def holding_action(self) -> np.ndarray:
        """The action that holds the current pose (pose mode) or commands (lengths mode)."""
        if self.cfg.action_mode == "lengths":
            return self._u.copy()
        p, q = self.ee_pose()
        return np.concatenate([p, q, np.zeros(6)])


def _pose_option(value: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        p, q = value
    except (TypeError, ValueError) as err:
        raise ValueError(f"option {name} must be ((x, y, z), (w, x, y, z)), got {value!r}") from err
    return as_vector(p, 3, f"{name} position"), as_quat(q, f"{name} quaternion")


class TrunkReachEnv(TrunkEnvBase):
    """Point to point (module docstring). After ``reset``: ``start_pose`` / ``goal_pose`` (the two
    task frames: (position (3,), quaternion (4,))), ``initial_pose`` (= the start pose),
    ``start_lengths`` (9,)."""

    task = "trunk_reach"
    OPTIONS = ("start_lengths", "goal_pose", "goal_lengths")

    def _reset_task(self, options: dict[str, Any]) -> None:
        unknown = sorted(set(options) - set(self.OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown} for {type(self).__name__}; known: {list(self.OPTIONS)}"
            )
        rng = self.np_random
        if "start_lengths" in options:
            u0 = as_vector(options["start_lengths"], 9, "start_lengths")
        else:
            u0 = (
                self.draw_lengths(NOMINAL_START, rng)
                if self.randomize_goal
                else cc_lengths(NOMINAL_START, self.trunk_spec)
            )
        if "goal_pose" in options:
            self.goal_pose = _pose_option(options["goal_pose"], "goal_pose")
        else:
            if "goal_lengths" in options:
                ug = as_vector(options["goal_lengths"], 9, "goal_lengths")
            else:
                ug = (
                    self.draw_lengths(NOMINAL_GOAL, rng)
                    if self.randomize_goal
                    else cc_lengths(NOMINAL_GOAL, self.trunk_spec)
                )
            self.goal_pose = self.settle(ug)
        self.start_lengths = u0
        self.start_pose = self.settle(u0)
        self.data_.time = 0.0
        self.initial_pose = self.start_pose
        self.data_.mocap_pos[self._cup_mocap] = [0.0, 0.0, -1.0]  # no cup in this task

    def _target(self) -> tuple[np.ndarray, np.ndarray]:
        return self.goal_pose

    def _is_success(self, pe: float, oe: float) -> bool:
        return pe <= self.cfg.position_tolerance and oe <= self.cfg.orientation_tolerance_deg


class TrunkTrackEnv(TrunkEnvBase):
    """Tracking a moving cup (module docstring). After ``reset``: ``cup_trajectory`` (times (N,),
    positions (N, 3), quaternions (N, 4) at the policy rate), ``cup_pose()`` now, ``target_pose()``
    (where the EE should be), ``initial_pose``; ``tracking_errors`` is the list of (position [m],
    orientation [deg]) errors of the steps so far."""

    task = "trunk_track"
    OPTIONS = ("cup_seed", "cup_trajectory", "start_lengths")

    def _reset_task(self, options: dict[str, Any]) -> None:
        unknown = sorted(set(options) - set(self.OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown} for {type(self).__name__}; known: {list(self.OPTIONS)}"
            )
        if "cup_trajectory" in options:
            try:
                cp = np.asarray(options["cup_trajectory"][0], float)
                cq = np.asarray(options["cup_trajectory"][1], float)
            except (TypeError, IndexError, ValueError) as err:
                raise ValueError(
                    "option cup_trajectory must be (positions (N, 3), quaternions (N, 4))"
                ) from err
            if cp.ndim != 2 or cp.shape[1] != 3 or cq.shape != (len(cp), 4) or not np.isfinite(cp).all():
                raise ValueError(
                    f"option cup_trajectory must be finite (N, 3) positions and (N, 4) quaternions, got "
                    f"{cp.shape} and {cq.shape}"
                )
            cq = cq / np.linalg.norm(cq, axis=1, keepdims=True)
            self.cup_seed = -1
            self.cup_trajectory = (np.arange(len(cp)) * self.dt, cp, cq)
            self._u_start = None
        else:
            seed = options.get("cup_seed")
            if seed is None:
                seed = int(self.np_random.integers(2**31)) if self.randomize_goal else 0
            self.cup_seed = int(seed)
            self.cup_trajectory = self.make_cup_trajectory(self.cup_seed)
        if "start_lengths" in options:
            u0 = as_vector(options["start_lengths"], 9, "start_lengths")
        elif self._u_start is not None:
            u0 = self._u_start
        else:
            u0 = self._start_for(self.cup_trajectory)
        self.initial_pose = self.settle(u0)
        self.data_.time = 0.0
        self.tracking_errors: list[tuple[float, float]] = []
        self._set_cup(0.0)

    def make_cup_trajectory(self, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The cup's pose at the policy rate for ``track_duration`` s: the tip pose of the trunk under
        a smooth random actuation (sum of three sines per CC parameter around the nominal start,
        simulated with the chambers following it), shifted by ``cup_offset`` along the tip axis.
        Deterministic in ``seed``; leaves the env's state as it was."""
        rng = np.random.default_rng([seed, 4])
        c = self.cfg
        n = int(round(c.track_duration / self.dt)) + 1
        t = np.arange(n) * self.dt
        base = NOMINAL_START + rng.uniform(-1, 1, (3, 3)) * np.asarray(c.frame_noise)
        amp = np.array([0.01, 0.25, 0.9])  # L, theta, phi
        freq = rng.uniform(0.05, 0.2, size=(3, 3, 3))
        phase = rng.uniform(0, 2 * np.pi, size=(3, 3, 3))
        w = rng.uniform(0.3, 1.0, size=(3, 3, 3))
        w = w / w.sum(-1, keepdims=True)
        params = base[None] + amp[None, None, :] * (
            w[None] * np.sin(2 * np.pi * freq[None] * t[:, None, None, None] + phase[None])
        ).sum(-1)
        params[..., 1] = np.abs(params[..., 1])
        state = self._save()
        try:
            self.settle(cc_lengths(params[0], self.trunk_spec))
            self._u_start = cc_lengths(params[0], self.trunk_spec)
            pos = np.zeros((n, 3))
            quat = np.zeros((n, 4))
            hand = self._hand
            self._hand = np.zeros(6)
            for i in range(n):
                self._u = cc_lengths(params[i], self.trunk_spec)
                if i:
                    self._physics(self.n_sub)
                p, q = self.ee_pose()
                R = np.zeros(9)
                mujoco.mju_quat2Mat(R, q)
                pos[i] = p + R.reshape(3, 3)[:, 2] * c.cup_offset
                quat[i] = q
            self._hand = hand
        finally:
            self._load(state)
        return t, pos, quat

    def _start_for(self, traj: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """Start lengths whose settled EE is near the first target of a given cup trajectory: a few
        iterations of the pose controller's Jacobian step on settled postures."""
        p_t, q_t = traj[1][0], traj[2][0]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q_t)
        p_t = p_t - R.reshape(3, 3)[:, 2] * self.cfg.cup_offset
        u = self.trunk_spec.rest_lengths.copy()
        for _ in range(8):
            p, q = self.settle(u)
            J = self.pose_jacobian()
            e = np.concatenate([p_t - p, 0.2 * rotation_error(q_t, q)])
            Jw = np.diag([1, 1, 1, 0.2, 0.2, 0.2]) @ J
            u = np.clip(
                u + Jw.T @ np.linalg.solve(Jw @ Jw.T + 1e-4 * np.eye(6), e), *self.trunk_spec.length_range
            )
        return u

    def _cup_index(self, time_s: float) -> int:
        t = self.cup_trajectory[0]
        return int(min(len(t) - 1, max(0, round(time_s / self.dt))))

    def cup_pose(self, time_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        i = self._cup_index(self._step * self.dt if time_s is None else time_s)
        return self.cup_trajectory[1][i].copy(), self.cup_trajectory[2][i].copy()

    def target_pose(self, time_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Where the EE should be: the cup pose moved back by ``cup_offset`` along the cup axis."""
        p, q = self.cup_pose(time_s)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        return p - R.reshape(3, 3)[:, 2] * self.cfg.cup_offset, q

    def _set_cup(self, time_s: float) -> None:
        p, q = self.cup_pose(time_s)
        self.data_.mocap_pos[self._cup_mocap] = p
        self.data_.mocap_quat[self._cup_mocap] = q

    def _target(self) -> tuple[np.ndarray, np.ndarray]:
        return self.target_pose()

    def _goal_obs(self) -> np.ndarray:
        p, q = self.cup_pose()
        return np.concatenate([p, q])

    def _after_step(self, info: dict[str, Any]) -> None:
        self._set_cup(self._step * self.dt)
        self.tracking_errors.append((info["position_error"], info["orientation_error_deg"]))
        info["mean_position_error"] = float(np.mean([e[0] for e in self.tracking_errors]))
        info["mean_orientation_error_deg"] = float(np.mean([e[1] for e in self.tracking_errors]))
        stable = info["failure_reason"] != "physics_instability"
        info["success"] = stable and info["mean_position_error"] <= self.cfg.tracking_tolerance
        if stable:
            info["failure_reason"] = "none" if info["success"] else "tracking_error"

    def _is_success(self, pe: float, oe: float) -> bool:
        if not getattr(self, "tracking_errors", None):
            return False
        return float(np.mean([e[0] for e in self.tracking_errors])) <= self.cfg.tracking_tolerance

    def _errors(self) -> tuple[float, float]:
        return super()._errors()
