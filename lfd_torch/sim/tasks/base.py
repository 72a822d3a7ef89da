"""Shared machinery of the assembly envs: rates, monitoring, failure reasons, frames, info.

Every task env is a :class:`AssemblyEnv`:

* physics at 1 kHz (the scene's ``timestep``); the torque controller runs at every physics step (or
  every ``physics_rate / controller_rate`` steps with the torque held in between); the policy acts
  at ``policy_rate`` (one :meth:`step` = ``physics_rate / policy_rate`` physics steps);
* every physics step is monitored: physics instability (non-finite state, exploding velocities,
  MuJoCo's bad-``qacc`` warning), excessive contact force / moment on the held part, unexpected
  collisions (robot touching anything, the part touching an obstacle, or touching the fixture
  outside the assembly zone). Each is recorded with the physics step, time and geom pair;
* ``terminated`` on success or a failure (instability, excessive force, and -- with
  ``abort_on_collision=True`` -- the first unexpected collision); ``truncated`` at the time limit
  (``failure_reason = "timeout"``). A blow-up never raises: the episode ends and ``info`` says why;
* ``info`` always carries ``success``, ``failure_reason`` (a :class:`FailureReason` value, ``"none"``
  while running / on success), ``insertion_depth`` [m], ``collisions`` (list of dicts),
  ``first_collision`` (dict or None), ``collision_step`` (policy step of the first unexpected
  collision or None), ``collided``, ``max_force`` [N] (low-passed, see ``force_filter_time``),
  ``wrench`` (at the end of the step) and ``wrench_mean`` (mean over the step's physics steps: an
  anti-aliased reading at the policy rate), ``time`` [s];
* ``env.unwrapped.model`` / ``.data`` are the MuJoCo model and data (as Gymnasium's MuJoCo envs).
"""

from __future__ import annotations

import dataclasses
import enum
import inspect
import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from types import MappingProxyType
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import torch

from lfd_torch.geometry import quat_to_matrix
from lfd_torch.sim.controllers.cartesian_impedance import ImpedanceGains
from lfd_torch.sim.tasks.drivers import Driver, make_driver
from lfd_torch.sim.tasks.scenes import FIXTURE_BODY, PART_SITE, SceneSpec

__all__ = [
    "FailureReason",
    "CollisionEvent",
    "TaskConfig",
    "TASK_CONFIG_DEFAULTS",
    "AssemblyEnv",
    "option_vector",
    "pose_option",
    "goal_option",
    "quat_mul",
    "quat_conj",
    "quat_to_mat",
    "mat_to_quat",
    "quat_from_axis_angle",
    "euler_xyz_from_mat",
    "EE_DOWN",
]

logger = logging.getLogger(__name__)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)

#: EE orientation pointing straight down with x = world x (w, x, y, z): pi about world x.
EE_DOWN = np.array([0.0, 1.0, 0.0, 0.0])


class FailureReason(enum.StrEnum):
    """Why an episode failed (``info["failure_reason"]`` holds the string value)."""

    NONE = "none"
    UNEXPECTED_COLLISION = "unexpected_collision"
    EXCESSIVE_FORCE = "excessive_force"
    TIMEOUT = "timeout"
    PHYSICS_INSTABILITY = "physics_instability"
    #: the commanded pose left the task's safety envelope (peg-in-hole force mode)
    LEFT_WORKSPACE = "left_workspace"


@dataclass
class CollisionEvent:
    """One unexpected contact.

    :ivar physics_step: physics step index since reset; :ivar policy_step: env step index (0-based)
    :ivar time: simulation time [s]; :ivar geom1 / geom2: geom names; :ivar body1 / body2: body names
    :ivar position: contact point (3,) [m] world; :ivar penetration: penetration depth [m] (>= 0)
    """

    physics_step: int
    policy_step: int
    time: float
    geom1: str
    geom2: str
    body1: str
    body2: str
    position: tuple[float, float, float]
    penetration: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# geom categories for the collision classifier
_OTHER, _PART, _ROBOT, _TARGET, _OBSTACLE = 0, 1, 2, 3, 4


#: Common defaults of the :class:`TaskConfig` fields: a field left ``None`` takes the task's own default
#: (:attr:`AssemblyEnv.config_defaults`), else this value.
TASK_CONFIG_DEFAULTS: Mapping[str, Any] = MappingProxyType(
    {
        "robot": "panda",
        "policy_rate": 10.0,
        "controller_rate": 1000.0,
        "max_episode_time": 20.0,
        "force_limit": 70.0,
        "torque_limit": 4.0,
        "abort_on_collision": False,
        "max_velocity": 50.0,
        "action_mode": "pose",
        "observation_mode": "default",
        "randomize_goal": False,
        "max_collision_events": 32,
        "terminate_on_success": True,
        "force_filter_time": 0.01,
        "success_check_every": 10,
        "extra": MappingProxyType({}),
    }
)


@dataclass(frozen=True)
class TaskConfig:
    """Options common to all task envs: a value (frozen; :meth:`replace` makes a changed copy).

    Every field defaults to ``None``, which means "the task's default": an env fills it from its own
    :attr:`~AssemblyEnv.config_defaults` (e.g. the peg env's ``"force"`` actions at 2 Hz), then from
    :data:`TASK_CONFIG_DEFAULTS`. So ``PegInHoleEnv(config=TaskConfig(policy_rate=5.0))`` changes the
    rate only, and keyword overrides (``PegInHoleEnv(config=cfg, policy_rate=5.0)``) build a new config
    and leave ``cfg`` as it was. ``env.cfg`` is the complete (resolved) config of an env.

    :param robot: ``"panda"`` (torque-controlled Panda, default) or ``"floating"`` (robot-free
        carrier; Cartesian actions only, zeros for joint readings).
    :param policy_rate: env steps per second [Hz].
    :param controller_rate: torque-controller updates per second [Hz] (<= 1000, divides 1000).
    :param max_episode_time: episode time limit [s] (truncation).
    :param force_limit: excessive-force threshold on ``|f|`` [N]; :param torque_limit: on ``|m|`` [Nm].
    :param abort_on_collision: terminate at the first unexpected collision.
    :param max_velocity: any ``|qvel|`` above this [m/s or rad/s] counts as a physics blow-up.
    :param action_mode: task-specific (see each env); :param observation_mode: task-specific.
    :param randomize_goal: sample the fixture (goal) pose at each reset.
    :param max_collision_events: how many collision events ``info["collisions"]`` keeps (an event is
        logged when a geom pair starts touching, not at every step of a sustained contact).
    :param terminate_on_success: end the episode (``terminated``) when the goal is reached; False
        keeps it running (``info["success"]`` then tells whether the goal holds at each step) --
        used by the demonstrators to record the final press / hold.
    :param force_filter_time: time constant [s] of the first-order low-pass on the wrench used for the
        excessive-force check (a real F/T chain filters too; impacts of stiff contacts last ~1 ms).
        0 checks the raw per-step wrench. ``max_force`` / ``max_moment`` report the filtered values.
    :param success_check_every: physics steps between success checks inside an env step (the episode
        ends as soon as the goal is reached, not only at the end of the env step).
    :param extra: free-form task options (read-only mapping once resolved).
    """

    robot: str | None = None
    policy_rate: float | None = None
    controller_rate: float | None = None
    max_episode_time: float | None = None
    force_limit: float | None = None
    torque_limit: float | None = None
    abort_on_collision: bool | None = None
    max_velocity: float | None = None
    action_mode: str | None = None
    observation_mode: str | None = None
    randomize_goal: bool | None = None
    max_collision_events: int | None = None
    terminate_on_success: bool | None = None
    force_filter_time: float | None = None
    success_check_every: int | None = None
    extra: Mapping[str, Any] | None = None

    def replace(self, **changes: Any) -> TaskConfig:
        """A copy with ``changes`` applied (``None`` = back to the task's default).

        :raises TypeError: for a name that is not a field (the message names it).
        """
        unknown = sorted(set(changes) - _TASK_CONFIG_FIELDS)
        if unknown:
            raise TypeError(
                f"unknown TaskConfig option(s) {unknown}; the fields are {sorted(_TASK_CONFIG_FIELDS)}"
            )
        return dataclasses.replace(self, **changes)

    def resolved(self, task_defaults: Mapping[str, Any] | None = None) -> TaskConfig:
        """The complete config: this config's fields, then ``task_defaults``, then
        :data:`TASK_CONFIG_DEFAULTS` for the fields still ``None``."""
        task = dict(task_defaults or {})
        unknown = sorted(set(task) - _TASK_CONFIG_FIELDS)
        if unknown:
            raise TypeError(f"unknown TaskConfig option(s) {unknown} in the task defaults")
        values: dict[str, Any] = {}
        for name in _TASK_CONFIG_FIELDS:
            v = getattr(self, name)
            if v is None:
                v = task.get(name, TASK_CONFIG_DEFAULTS[name])
            values[name] = v
        values["extra"] = MappingProxyType(dict(values["extra"]))
        return TaskConfig(**values)


_TASK_CONFIG_FIELDS = frozenset(f.name for f in dataclasses.fields(TaskConfig))
assert _TASK_CONFIG_FIELDS == set(TASK_CONFIG_DEFAULTS), "TASK_CONFIG_DEFAULTS must cover every field"


# ---------------------------------------------------------------------------------------------- math
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion)."""
    q = np.asarray(q, float)
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a (w, x, y, z) quaternion."""
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(m, float).reshape(9))
    return -q if q[0] < 0 else q


def quat_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` [rad] about ``axis``."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


def euler_xyz_from_mat(m: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z (roll, pitch, yaw) Euler angles [rad] of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    This is the convention of seed 002's ``(alpha, beta, gamma)`` in this project (= SciPy
    ``Rotation.as_euler("xyz")``, lowercase = extrinsic); pitch in [-pi/2, pi/2], roll and yaw in
    (-pi, pi].
    """
    r = np.asarray(m, float)
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    if abs(r[2, 0]) < 1.0 - 1e-9:
        roll = np.arctan2(r[2, 1], r[2, 2])
        yaw = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = np.arctan2(-r[0, 1], r[1, 1])
    return np.array([roll, pitch, yaw])


# ------------------------------------------------------------------------------------- reset options
def option_vector(value: Any, name: str, size: int) -> np.ndarray:
    """``value`` as a finite float64 vector of shape ``(size,)``; ``ValueError`` naming ``name``."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from err
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def _option_pair(value: Any, name: str, what: str) -> tuple[Any, Any]:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"reset option {name!r} must be a pair {what}, got {value!r}")
    return value[0], value[1]


def pose_option(value: Any, name: str = "initial_pose") -> tuple[np.ndarray, np.ndarray]:
    """A ``(position (3,), quaternion (4,) w-x-y-z)`` reset option, checked: finite, non-zero
    quaternion (it is normalised where it is used). ``ValueError`` naming the option otherwise."""
    p, q = _option_pair(value, name, "(position (3,), quaternion (4,))")
    pos = option_vector(p, f"reset option {name!r} position", 3)
    quat = option_vector(q, f"reset option {name!r} quaternion", 4)
    if not np.linalg.norm(quat) > 1e-9:
        raise ValueError(f"reset option {name!r} quaternion must be non-zero, got {quat.tolist()}")
    return pos, quat


def goal_option(value: Any, name: str = "goal") -> tuple[np.ndarray, float]:
    """A ``(fixture position (3,), yaw [rad])`` reset option, checked (finite); ``ValueError`` naming
    the option otherwise."""
    p, yaw = _option_pair(value, name, "(fixture position (3,), yaw [rad])")
    pos = option_vector(p, f"reset option {name!r} position", 3)
    y = option_vector([yaw] if np.ndim(yaw) == 0 else yaw, f"reset option {name!r} yaw", 1)
    return pos, float(y[0])


# ----------------------------------------------------------------------------------------------- env
class AssemblyEnv(gym.Env, ABC):
    """Base class of the assembly envs (see the module docstring). Subclasses implement the task."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}
    #: names of the task's action / observation modes (subclasses extend)
    action_modes: tuple[str, ...] = ("pose", "delta")
    observation_modes: tuple[str, ...] = ("default",)
    #: "delta" action scale: max translation [m] / rotation [rad] per env step
    delta_scale: tuple[float, float] = (0.005, np.radians(3.0))

    #: the task's own defaults of :class:`TaskConfig` fields (a partial config keeps them)
    config_defaults: ClassVar[Mapping[str, Any]] = MappingProxyType({})
    #: the keys :meth:`reset` accepts in ``options`` (tasks extend; any other key is an error)
    reset_options: ClassVar[tuple[str, ...]] = ("goal", "initial_pose")

    def __init__(
        self, config: TaskConfig | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        """:param config: a (partial) :class:`TaskConfig`; never modified.
        :param kwargs: :class:`TaskConfig` fields that override ``config``'s."""
        if config is not None and not isinstance(config, TaskConfig):
            raise TypeError(f"config must be a TaskConfig, got {type(config).__name__}")
        base = config if config is not None else TaskConfig()
        try:
            base = base.replace(**kwargs)
        except TypeError as err:
            raise TypeError(f"{type(self).__name__}: {err}") from None
        cfg = base.resolved(self._config_defaults())
        self.cfg: TaskConfig = cfg
        if cfg.action_mode not in self.action_modes:
            raise ValueError(f"action_mode must be one of {self.action_modes}, got {cfg.action_mode!r}")
        if cfg.observation_mode not in self.observation_modes:
            raise ValueError(
                f"observation_mode must be one of {self.observation_modes}, got {cfg.observation_mode!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        if cfg.robot == "floating" and cfg.action_mode in ("joint_delta", "force"):
            raise ValueError(f"action_mode {cfg.action_mode!r} needs the Panda (robot='panda')")
        self.spec_scene: SceneSpec = self._make_scene()
        self.driver: Driver = make_driver(cfg.robot, self.spec_scene, ImpedanceGains.approaching())
        m = self.driver.model
        self.physics_rate = 1.0 / m.opt.timestep
        ratio = self.physics_rate / cfg.policy_rate
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"policy_rate {cfg.policy_rate} Hz must divide the physics rate {self.physics_rate} Hz"
            )
        self.n_substeps = int(round(ratio))
        cr = self.physics_rate / cfg.controller_rate
        if abs(cr - round(cr)) > 1e-6 or round(cr) < 1:
            raise ValueError(f"controller_rate {cfg.controller_rate} Hz must divide {self.physics_rate} Hz")
        self.controller_every = int(round(cr))
        self.max_policy_steps = int(round(cfg.max_episode_time * cfg.policy_rate))
        self._fixture = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, FIXTURE_BODY)
        self._part_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, PART_SITE)
        self._fixture_pos0 = m.body_pos[self._fixture].copy()
        self._fixture_quat0 = m.body_quat[self._fixture].copy()
        self._geom_cat = self._classify_geoms()
        self._renderer: mujoco.Renderer | None = None
        self.action_space = self._make_action_space()
        self.observation_space = self._make_observation_space()
        self._reset_bookkeeping()
        #: why step() must refuse until a reset succeeds ("" once one has)
        self._needs_reset = "step() called before reset()"

    def _config_defaults(self) -> Mapping[str, Any]:
        """The task's :class:`TaskConfig` defaults for this instance (:attr:`config_defaults`; a task
        whose defaults depend on its constructor arguments overrides this)."""
        return self.config_defaults

    # ------------------------------------------------------------------ to implement per task
    @abstractmethod
    def _make_scene(self) -> SceneSpec:
        """The task's scene (geometry, frames, contact parameters)."""

    #: half-widths of the goal randomisation (``TaskConfig.randomize_goal``): x / y offset [m], yaw [deg]
    goal_offset_range: float = 0.0
    goal_yaw_range_deg: float = 0.0

    def _sample_goal(self, options: dict[str, Any]) -> tuple[np.ndarray, float]:
        """Fixture position (3,) and yaw [rad] for this episode: ``options["goal"]`` if given, else the
        nominal pose, uniformly offset within the class's ranges when ``randomize_goal`` is set."""
        if "goal" in options:
            pos, yaw = options["goal"]
            return np.asarray(pos, float), float(yaw)
        if not self.cfg.randomize_goal or (self.goal_offset_range == 0 and self.goal_yaw_range_deg == 0):
            return self._fixture_pos0.copy(), 0.0
        rng = self.np_random
        r, y = self.goal_offset_range, self.goal_yaw_range_deg
        off = np.array([rng.uniform(-r, r), rng.uniform(-r, r), 0.0])
        return self._fixture_pos0 + off, float(np.radians(rng.uniform(-y, y)))

    @abstractmethod
    def _sample_start(self, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Initial EE pose (position (3,), quaternion (4,))."""

    @abstractmethod
    def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
        """Whether the part site (fixture-frame position) is where fixture contact is expected."""

    @abstractmethod
    def _insertion_depth(self) -> float:
        """How far the part is inserted [m] (reported in ``info``)."""

    @abstractmethod
    def _is_success(self) -> bool:
        """Whether the part is assembled (seated / latched)."""

    def _reward(self, success: bool, failure: FailureReason) -> float:
        """Default dense reward: progress towards the goal, +1 on success, -1 on failure."""
        p, _ = self.driver.ee_pose()
        d = float(np.linalg.norm(p - self.goal_pos))
        r = -d
        if success:
            r += 1.0
        elif failure not in (FailureReason.NONE, FailureReason.TIMEOUT):
            r -= 1.0
        return r

    # ------------------------------------------------------------------ spaces
    def _make_action_space(self) -> gym.spaces.Box:
        if self.cfg.action_mode == "pose":
            # [p (3) world, q (4) (w, x, y, z), w_ff (6) project convention, phase (1) in [0, 1]]
            c = self._fixture_pos0
            low = np.concatenate([c - 0.6, -np.ones(4), [-60, -60, -60, -5, -5, -5], [0.0]])
            high = np.concatenate([c + 0.6, np.ones(4), [60, 60, 60, 5, 5, 5], [1.0]])
            return gym.spaces.Box(low.astype(np.float64), high.astype(np.float64), dtype=np.float64)
        if self.cfg.action_mode == "delta":
            return gym.spaces.Box(-np.ones(6), np.ones(6), dtype=np.float64)
        return self._task_action_space()

    def _task_action_space(self) -> gym.spaces.Box:  # pragma: no cover - overridden where used
        raise ValueError(self.cfg.action_mode)

    def _make_observation_space(self) -> gym.spaces.Box:
        n = self._observation_size()
        return gym.spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)

    def _observation_size(self) -> int:
        return (
            int(self._get_obs_default(probe=True).shape[0])
            if self.cfg.observation_mode == "default"
            else int(self._task_observation(probe=True).shape[0])
        )

    # ------------------------------------------------------------------ properties
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model."""
        return self.driver.model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data."""
        return self.driver.data

    @property
    def dt(self) -> float:
        """Seconds per env step."""
        return self.n_substeps / self.physics_rate

    # ------------------------------------------------------------------ frames
    def set_goal(self, pos: np.ndarray, yaw: float) -> None:
        """Move the fixture (and so the goal) to ``pos`` with ``yaw`` about world z; runs mj_forward."""
        m = self.model
        m.body_pos[self._fixture] = pos
        m.body_quat[self._fixture] = quat_from_axis_angle(np.array([0, 0, 1.0]), yaw)
        mujoco.mj_forward(m, self.data)
        self.fixture_pos = np.asarray(pos, float).copy()
        self.fixture_rot = quat_to_mat(m.body_quat[self._fixture])
        self.goal_quat = quat_mul(m.body_quat[self._fixture], EE_DOWN)
        r_goal = self.goal_rot = quat_to_mat(self.goal_quat)
        self.goal_pos = (
            self.fixture_pos + self.fixture_rot @ self._goal_point() - r_goal @ self.spec_scene.part_offset
        )

    def _goal_point(self) -> np.ndarray:
        """Part-site goal in the fixture frame (3,) (the fixture origin unless a task says otherwise)."""
        return np.zeros(3)

    def fixture_to_ee_pose(
        self, p_fix: np.ndarray, q_rel: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """EE pose (world) that puts the part site at fixture-frame point ``p_fix``.

        :param q_rel: rotation (w, x, y, z) of the part relative to the goal orientation, applied in
            the fixture frame (None = aligned).
        """
        qf = self.model.body_quat[self._fixture]
        q_goal = quat_mul(qf, EE_DOWN)
        q = q_goal if q_rel is None else quat_mul(quat_mul(qf, q_rel), EE_DOWN)
        r = quat_to_mat(q)
        p_part = self.fixture_pos + self.fixture_rot @ np.asarray(p_fix, float)
        return p_part - r @ self.spec_scene.part_offset, q

    def ee_to_fixture(self, p_ee: np.ndarray, q_ee: np.ndarray) -> np.ndarray:
        """Part-site positions in the fixture frame for EE poses (the inverse of :meth:`fixture_to_ee_pose`).

        :param p_ee: ``(N, 3)`` EE positions (world); :param q_ee: ``(N, 4)`` EE orientations (w, x, y, z).
        :returns: ``(N, 3)`` the part site's position in the fixture frame for each pose.
        """
        p = np.atleast_2d(np.asarray(p_ee, float))
        q = np.atleast_2d(np.asarray(q_ee, float))
        if p.shape[-1] != 3 or q.shape[-1] != 4 or p.shape[0] != q.shape[0]:
            raise ValueError(f"need p_ee (N, 3) and q_ee (N, 4), got {p.shape} and {q.shape}")
        r = quat_to_matrix(torch.as_tensor(q / np.linalg.norm(q, axis=-1, keepdims=True))).numpy()
        off = np.asarray(self.spec_scene.part_offset, float)
        part = p + r @ off
        return (part - self.fixture_pos) @ self.fixture_rot

    def part_in_fixture(self) -> np.ndarray:
        """Part-site position in the fixture frame (3,)."""
        return self.fixture_rot.T @ (self.data.site_xpos[self._part_site] - self.fixture_pos)

    def part_rotation_in_fixture(self) -> np.ndarray:
        """Rotation of the part relative to its goal orientation, in the fixture frame (3, 3)."""
        r_ee = self.data.site_xmat[self.driver.ee_site].reshape(3, 3)
        return self.fixture_rot.T @ (r_ee @ self.goal_rot.T) @ self.fixture_rot

    # ------------------------------------------------------------------ collisions
    def _classify_geoms(self) -> np.ndarray:
        m = self.driver.model
        cat = np.full(m.ngeom, _OTHER, dtype=np.int8)
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if any(name.startswith(p) for p in self.spec_scene.target_prefixes):
                cat[g] = _TARGET
            elif any(name.startswith(p) for p in self.spec_scene.obstacle_prefixes):
                cat[g] = _OBSTACLE
        cat[self.driver.robot_geoms] = _ROBOT
        cat[self.driver.part_geoms] = _PART
        return cat

    def _unexpected_contacts(self) -> list[int]:
        d = self.data
        n = d.ncon
        if n == 0:
            return []
        geoms = d.contact.geom[:n]
        c = self._geom_cat[geoms]
        c1, c2 = c[:, 0], c[:, 1]
        robot = ((c1 == _ROBOT) & (c2 != _ROBOT)) | ((c2 == _ROBOT) & (c1 != _ROBOT))
        part = (c1 == _PART) | (c2 == _PART)
        other = np.where(c1 == _PART, c2, c1)
        bad = robot | (part & ((other == _OBSTACLE) | (other == _OTHER)))
        touching_target = part & (other == _TARGET)
        if touching_target.any() and not self._in_assembly_zone(self.part_in_fixture()):
            bad |= touching_target
        if not bad.any():
            return []
        return [int(i) for i in np.flatnonzero(bad)]

    def _record_collision(self, i: int) -> CollisionEvent:
        m, d = self.model, self.data
        con = d.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])

        def nm(obj: mujoco.mjtObj, k: int) -> str:
            return mujoco.mj_id2name(m, obj, k) or f"#{k}"

        return CollisionEvent(
            physics_step=self._physics_steps,
            policy_step=self._policy_steps,
            time=float(d.time),
            geom1=nm(mujoco.mjtObj.mjOBJ_GEOM, g1),
            geom2=nm(mujoco.mjtObj.mjOBJ_GEOM, g2),
            body1=nm(mujoco.mjtObj.mjOBJ_BODY, b1),
            body2=nm(mujoco.mjtObj.mjOBJ_BODY, b2),
            position=tuple(float(x) for x in con.pos),
            penetration=float(max(0.0, -con.dist)),
        )

    # ------------------------------------------------------------------ monitoring
    def _reset_bookkeeping(self) -> None:
        self._physics_steps = 0
        self._policy_steps = 0
        self.collisions: list[CollisionEvent] = []
        self.first_collision: CollisionEvent | None = None
        self.failure = FailureReason.NONE
        self.failure_detail = ""
        self.max_force = 0.0
        self.max_moment = 0.0
        self.last_wrench = np.zeros(6)
        self._wf = np.zeros(6)
        self._wf_active = False
        tau = self.cfg.force_filter_time
        self._alpha = 1.0 if tau <= 0 else min(1.0, self.driver.model.opt.timestep / tau)
        self._active_pairs: set[tuple[int, int]] = set()
        self._wsum = np.zeros(6)
        self._wn = 0
        self._reached = False
        self._prev_depth = 0.0
        self._done = False
        self._badqacc0 = 0

    def _monitor(self, _i: int) -> bool:
        """Called after every physics step; returns True to stop the episode now."""
        self._physics_steps += 1
        d = self.driver.data
        # physics blow-up: non-finite state, exploding speeds or MuJoCo's own bad-qacc reset
        qv = d.qvel
        vmax = max(float(qv.max()), -float(qv.min())) if qv.size else 0.0
        if (
            not math.isfinite(vmax)
            or vmax > self.cfg.max_velocity
            or d.warning[_BADQACC].number > self._badqacc0
        ):
            self.failure = FailureReason.PHYSICS_INSTABILITY
            self.failure_detail = f"max |qvel| = {vmax:.3g} at t = {d.time:.4f} s"
            return True
        every = self.cfg.success_check_every
        if (
            every > 0
            and self.cfg.terminate_on_success
            and self._physics_steps % every == 0
            and self._is_success()
        ):
            self._reached = True
            return True
        self._wn += 1
        if d.ncon == 0:
            if self._wf_active:
                self._wf *= 1.0 - self._alpha
                if float(np.abs(self._wf).max()) < 1e-6:
                    self._wf[:] = 0.0
                    self._wf_active = False
            return False
        w = self.driver.wrench()
        if not np.all(np.isfinite(w)):
            self.failure = FailureReason.PHYSICS_INSTABILITY
            self.failure_detail = f"non-finite wrench at t = {d.time:.4f} s"
            return True
        self._wf += self._alpha * (w - self._wf)
        self._wf_active = True
        self._wsum += w
        wf = self._wf
        f, mo = float(np.linalg.norm(wf[:3])), float(np.linalg.norm(wf[3:]))
        self.max_force = max(self.max_force, f)
        self.max_moment = max(self.max_moment, mo)
        if f > self.cfg.force_limit or mo > self.cfg.torque_limit:
            self.failure = FailureReason.EXCESSIVE_FORCE
            self.failure_detail = f"|f| = {f:.1f} N, |m| = {mo:.2f} Nm at t = {d.time:.4f} s"
            return True
        bad = self._unexpected_contacts()
        if not bad:
            self._active_pairs = set()
            return False
        geoms = self.data.contact.geom
        pairs = {(int(geoms[i, 0]), int(geoms[i, 1])): i for i in bad}
        if pairs.keys() - self._active_pairs:
            # an event when a pair starts touching (not at every step of a sustained contact)
            for pair, i in pairs.items():
                if pair in self._active_pairs:
                    continue
                ev = self._record_collision(i)
                if self.first_collision is None:
                    self.first_collision = ev
                if len(self.collisions) < self.cfg.max_collision_events:
                    self.collisions.append(ev)
        self._active_pairs = set(pairs)
        if self.cfg.abort_on_collision:
            self.failure = FailureReason.UNEXPECTED_COLLISION
            ev = self.first_collision
            assert ev is not None
            self.failure_detail = f"{ev.geom1} / {ev.geom2} at t = {ev.time:.4f} s (step {ev.policy_step})"
            return True
        return False

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """Start an episode. ``options`` keys: :attr:`reset_options` (``"goal"``: ``(fixture
        position (3,), yaw [rad])``, ``"initial_pose"``: ``(EE position (3,), quaternion (4,))``, and
        the task's own); an unknown key or a bad value raises ``ValueError`` naming it, before any
        state changes. Until a reset succeeds, :meth:`step` raises."""
        self._needs_reset = "the last reset() raised"
        options = self._validated_options(options)
        super().reset(seed=seed)
        self._reset_bookkeeping()
        pos, yaw = self._sample_goal(options)
        mujoco.mj_resetData(self.model, self.data)
        self.set_goal(pos, yaw)
        self.driver.set_gains(ImpedanceGains.approaching())  # before placing the robot: reproducible
        for _attempt in range(50):
            if "initial_pose" in options:
                p0, q0 = (np.asarray(x, float).copy() for x in options["initial_pose"])
                q0 = q0 / np.linalg.norm(q0)
            else:
                p0, q0 = self._sample_start(options)
            ok = self.driver.reset(p0, q0, seed=int(self.np_random.integers(1 << 30)))
            mujoco.mj_forward(self.model, self.data)
            # a start whose robot configuration already touches something is drawn again
            if "initial_pose" in options or not self._unexpected_contacts():
                break
        self._badqacc0 = int(self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        self.initial_pose = (p0.copy(), q0.copy())
        self._target_pos, self._target_quat = p0.copy(), q0.copy()
        self._reset_task(options)
        self._prev_depth = self._insertion_depth()
        info = self._info(False)
        info["ik_converged"] = ok
        obs = self._get_obs()
        self._needs_reset = ""
        return obs, info

    def _validated_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """Check ``reset(options=...)``: known keys only, well-formed values (see :meth:`reset`)."""
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
        opts = dict(options)
        unknown = sorted(str(k) for k in set(opts) - set(self.reset_options))
        if unknown:
            ctor = inspect.signature(type(self).__init__).parameters
            hint = [
                f"{k!r} is an argument of {type(self).__name__}(...), not a reset option"
                for k in unknown
                if k in ctor or k in _TASK_CONFIG_FIELDS
            ]
            raise ValueError(
                f"{type(self).__name__}.reset: unknown option(s) {unknown}; the options are "
                f"{list(self.reset_options)}" + ("".join(f"; {h}" for h in hint))
            )
        if "goal" in opts:
            opts["goal"] = goal_option(opts["goal"])
        if "initial_pose" in opts:
            opts["initial_pose"] = pose_option(opts["initial_pose"])
        return self._validated_task_options(opts)

    def _validated_task_options(self, options: dict[str, Any]) -> dict[str, Any]:
        """Hook: check the task's own reset options (keys beyond ``goal`` / ``initial_pose``)."""
        return options

    def _reset_task(self, options: dict[str, Any]) -> None:
        """Hook for task state after the robot is placed (latches, action state ...)."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise RuntimeError(f"{self._needs_reset}: call reset() (until it succeeds) before step()")
        if self._done:
            raise RuntimeError("step() called on a finished episode: call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            self.failure = FailureReason.PHYSICS_INSTABILITY
            self.failure_detail = "non-finite action"
            stop = True
        else:
            self._apply_action(np.clip(a, self.action_space.low, self.action_space.high))
            self._wsum[:] = 0.0
            self._wn = 0
            stop = self._run_physics(self.n_substeps)
        self._policy_steps += 1
        success = False
        if self.failure != FailureReason.PHYSICS_INSTABILITY:
            # (a failure is only ever set when the episode stops: collisions without
            # abort_on_collision are logged in info["collisions"], success is judged geometrically)
            success = (self._reached or self._is_success()) and self.failure == FailureReason.NONE
        terminated = bool((success and self.cfg.terminate_on_success) or stop)
        truncated = False
        if not terminated and self._policy_steps >= self.max_policy_steps:
            truncated = True
            self.failure = FailureReason.TIMEOUT
            self.failure_detail = f"time limit {self.cfg.max_episode_time} s"
        reward = float(self._reward(success, self.failure))
        self._done = terminated or truncated
        if terminated and not success:
            logger.warning(
                "%s: episode failed (%s): %s", type(self).__name__, self.failure.value, self.failure_detail
            )
        obs = self._get_obs()
        info = self._info(success)
        self._prev_depth = info["insertion_depth"]
        return obs, reward, terminated, truncated, info

    def _run_physics(self, n: int) -> bool:
        """Run ``n`` monitored physics steps; True when the episode must stop (failure)."""
        drv = self.driver
        if self.controller_every == 1:
            drv.step(n, monitor=self._monitor)
            return self._sanitize() or self.failure != FailureReason.NONE
        # controller at a lower rate: hold torques between updates
        done = 0
        while done < n:
            k = min(self.controller_every, n - done)
            drv.step(1)
            if self._monitor(0):
                break
            stop = False
            for _ in range(k - 1):
                mujoco.mj_step(self.model, self.data)
                if self._monitor(0):
                    stop = True
                    break
            if stop:
                break
            done += k
        return self._sanitize() or self.failure not in (FailureReason.NONE,)

    def _sanitize(self) -> bool:
        """After a blow-up, reset the state to something finite so readers never see NaN."""
        d = self.data
        if self.failure == FailureReason.PHYSICS_INSTABILITY or not (
            np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
        ):
            if self.failure != FailureReason.PHYSICS_INSTABILITY:
                self.failure = FailureReason.PHYSICS_INSTABILITY
                self.failure_detail = "non-finite state"
            bad = ~np.isfinite(d.qpos)
            d.qpos[bad] = self.model.qpos0[bad]
            d.qvel[:] = 0.0
            d.qacc[:] = 0.0
            d.ctrl[:] = 0.0
            d.xfrc_applied[:] = 0.0
            mujoco.mj_forward(self.model, d)
            return True
        return False

    # ------------------------------------------------------------------ snapshots
    _SNAP_ATTRS = (
        "_physics_steps",
        "_policy_steps",
        "first_collision",
        "failure",
        "failure_detail",
        "max_force",
        "max_moment",
        "_prev_depth",
        "_done",
        "_reached",
        "_target_pos",
        "_target_quat",
    )

    def snapshot(self) -> dict[str, Any]:
        """Copy of the full simulation + controller + episode state (for replays, see demonstrators)."""
        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        snap: dict[str, Any] = {k: getattr(self, k) for k in self._SNAP_ATTRS}
        snap["_wf"] = self._wf.copy()
        snap["_wf_active"] = self._wf_active
        snap["collisions"] = list(self.collisions)
        snap["_active_pairs"] = set(self._active_pairs)
        snap["_state"] = state
        snap["_control"] = self.driver.control_state()
        return snap

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a :meth:`snapshot` (the episode continues from there)."""
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, snap["_state"], mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(m, d)
        for k in self._SNAP_ATTRS:
            v = snap[k]
            setattr(self, k, v.copy() if isinstance(v, np.ndarray) else v)
        self._wf = snap["_wf"].copy()
        self._wf_active = snap["_wf_active"]
        self.collisions = list(snap["collisions"])
        self._active_pairs = set(snap["_active_pairs"])
        self.driver.set_control_state(snap["_control"])

    # ------------------------------------------------------------------ actions
    def _apply_action(self, a: np.ndarray) -> None:
        mode = self.cfg.action_mode
        if mode == "pose":
            q = a[3:7]
            n = np.linalg.norm(q)
            q = self._target_quat if n < 1e-6 else q / n
            self._target_pos, self._target_quat = a[:3].copy(), q
            # k_pos linear in the phase, the other gains by the seed 000 rule (lfd_torch.impedance)
            self.driver.set_gains(ImpedanceGains.at_phase(float(a[13])))
            self.driver.set_target(self._target_pos, q, a[7:13])
        elif mode == "delta":
            dp = a[:3] * self.delta_scale[0]
            dr = a[3:6] * self.delta_scale[1]
            self._target_pos = self._target_pos + dp
            ang = float(np.linalg.norm(dr))
            if ang > 1e-12:
                self._target_quat = quat_mul(quat_from_axis_angle(dr, ang), self._target_quat)
            self.driver.set_target(self._target_pos, self._target_quat, np.zeros(6))
        else:
            self._apply_task_action(a)

    def _apply_task_action(self, a: np.ndarray) -> None:  # pragma: no cover - overridden where used
        raise ValueError(self.cfg.action_mode)

    # ------------------------------------------------------------------ observations / info
    def _get_obs(self) -> np.ndarray:
        if self.cfg.observation_mode == "default":
            return self._get_obs_default()
        return self._task_observation()

    def _get_obs_default(self, probe: bool = False) -> np.ndarray:
        """``[ee_pos (3), ee_quat (4), ee_twist (6), wrench (6), q (7), qd (7)]`` (33,)."""
        if probe:
            return np.zeros(33)
        p, q = self.driver.ee_pose()
        return np.concatenate(
            [
                p,
                q,
                self.driver.ee_velocity(),
                self.driver.wrench(),
                self.driver.joint_positions(),
                self.driver.joint_velocities(),
            ]
        )

    def _task_observation(self, probe: bool = False) -> np.ndarray:  # pragma: no cover - overridden
        raise ValueError(self.cfg.observation_mode)

    def _info(self, success: bool) -> dict[str, Any]:
        w = self.driver.wrench()
        self.last_wrench = w
        fc = self.first_collision
        return {
            "success": bool(success),
            "is_success": bool(success),
            "failure_reason": self.failure.value,
            "failure_detail": self.failure_detail,
            "insertion_depth": float(self._insertion_depth()),
            "collisions": [c.as_dict() for c in self.collisions],
            "first_collision": None if fc is None else fc.as_dict(),
            "collision_step": None if fc is None else fc.policy_step,
            "collided": fc is not None,
            "max_force": float(self.max_force),
            "max_moment": float(self.max_moment),
            "wrench": w,
            "wrench_mean": self._wsum / self._wn if self._wn else w,
            "time": float(self.data.time),
        }

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        cam = mujoco.MjvCamera()
        cam.lookat[:] = self.fixture_pos + np.array([0.0, 0.0, 0.05])
        cam.distance, cam.azimuth, cam.elevation = 0.55, 150.0, -30.0
        self._renderer.update_scene(self.data, cam)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
