"""Shared machinery of the assembly envs: rates, monitoring, failure reasons, frames, info.

Every task env is a :class:`AssemblyEnv`:

* physics at 1 kHz (the scene's ``timestep``); the torque controller runs at every physics step (or
  every ``physics_rate / controller_rate`` steps with the torque held in between); the policy acts
  at ``policy_rate`` (one :meth:`step` = ``physics_rate / policy_rate`` physics steps);
* every physics step is monitored (:class:`~lfd_torch.sim.tasks.monitor.TaskMonitor`,
  ``env.monitor``, which owns the monitoring state and its snapshot): physics instability
  (non-finite state, exploding velocities, MuJoCo's bad-``qacc`` warning), excessive contact
  force / moment on the held part, unexpected collisions (robot touching anything, the part
  touching an obstacle, or touching the fixture outside the assembly zone). Each is recorded with
  the physics step, time and geom pair;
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

import inspect
import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import torch

from lfd_torch.geometry import quat_to_matrix as quat_to_matrix_torch
from lfd_torch.geometry.quat_np import axis_angle_to_quat, quat_conj, quat_mul, quat_to_matrix
from lfd_torch.sim._kernels import abs_max
from lfd_torch.sim.controllers.cartesian_impedance import ImpedanceGains
from lfd_torch.sim.tasks.config import _TASK_CONFIG_FIELDS, TASK_CONFIG_DEFAULTS, TaskConfig
from lfd_torch.sim.tasks.drivers import Driver, make_driver
from lfd_torch.sim.tasks.monitor import (
    CollisionEvent,
    FailureReason,
    FixtureZone,
    TaskMonitor,
    geom_categories,
)
from lfd_torch.sim.tasks.options import (
    EE_DOWN,
    euler_xyz_from_mat,
    goal_option,
    option_vector,
    pose_option,
    quat_from_axis_angle,
    quat_to_mat,
)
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
    "quat_from_axis_angle",
    "euler_xyz_from_mat",
    "EE_DOWN",
]

logger = logging.getLogger(__name__)


def _monitor_field(name: str, doc: str) -> property:
    """An env attribute that reads and writes ``env.monitor.<name>``."""
    return property(
        lambda self: getattr(self.monitor, name), lambda self, v: setattr(self.monitor, name, v), doc=doc
    )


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
        # views into MjData (valid for its lifetime): read at every success / zone check
        self._part_xpos = self.driver.data.site_xpos[self._part_site]
        self._ee_xmat = self.driver.data.site_xmat[self.driver.ee_site].reshape(3, 3)
        self._ee_xpos = self.driver.data.site_xpos[self.driver.ee_site]
        #: (phase, ImpedanceGains.at_phase(phase)) of the last "pose" action
        self._phase_gains: tuple[float, ImpedanceGains] = (math.nan, ImpedanceGains.approaching())
        self._fixture_pos0 = m.body_pos[self._fixture].copy()
        self._fixture_quat0 = m.body_quat[self._fixture].copy()
        self._geom_cat = geom_categories(m, self.spec_scene, self.driver.robot_geoms, self.driver.part_geoms)
        self.monitor = TaskMonitor(
            m, self.driver.data, self.driver, self._geom_cat, cfg,
            self._is_success, self._in_assembly_zone, self.part_in_fixture,
            self._compiled_zone(), self._part_xpos,
        )  # fmt: skip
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

    def _assembly_zone(self) -> FixtureZone | None:
        """``_in_assembly_zone`` as a :class:`FixtureZone` (checked in compiled code at every physics
        step in contact), or None (the default: the monitor calls ``_in_assembly_zone``)."""
        return None

    def _compiled_zone(self) -> FixtureZone | None:
        """:meth:`_assembly_zone`, unless a subclass overrides ``_in_assembly_zone`` below the class
        that declared the zone (its zone then differs: the monitor calls the Python predicate)."""
        zone = self._assembly_zone()
        mro = type(self).__mro__
        owner = {
            name: next(c for c in mro if name in vars(c)) for name in ("_assembly_zone", "_in_assembly_zone")
        }
        return zone if owner["_assembly_zone"] is owner["_in_assembly_zone"] else None

    @abstractmethod
    def _insertion_depth(self) -> float:
        """How far the part is inserted [m] (reported in ``info``)."""

    @abstractmethod
    def _is_success(self) -> bool:
        """Whether the part is assembled (seated / latched)."""

    def _reward(self, success: bool, failure: FailureReason) -> float:
        """Default dense reward: progress towards the goal, +1 on success, -1 on failure."""
        e = self._ee_xpos - self.goal_pos  # (the EE position of driver.ee_pose())
        d = math.sqrt(e.dot(e))  # = np.linalg.norm(e)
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
        m.body_quat[self._fixture] = axis_angle_to_quat(np.array([0, 0, 1.0]), yaw)
        mujoco.mj_forward(m, self.data)
        self.fixture_pos = np.asarray(pos, float).copy()
        self.fixture_rot = quat_to_matrix(m.body_quat[self._fixture])
        self.goal_quat = quat_mul(m.body_quat[self._fixture], EE_DOWN)
        self.monitor.set_fixture_frame(self.fixture_pos, self.fixture_rot)
        r_goal = self.goal_rot = quat_to_matrix(self.goal_quat)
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
        r = quat_to_matrix(q)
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
        r = quat_to_matrix_torch(torch.as_tensor(q / np.linalg.norm(q, axis=-1, keepdims=True))).numpy()
        off = np.asarray(self.spec_scene.part_offset, float)
        part = p + r @ off
        return (part - self.fixture_pos) @ self.fixture_rot

    def part_in_fixture(self) -> np.ndarray:
        """Part-site position in the fixture frame (3,)."""
        return self.fixture_rot.T @ (self._part_xpos - self.fixture_pos)

    def part_rotation_in_fixture(self) -> np.ndarray:
        """Rotation of the part relative to its goal orientation, in the fixture frame (3, 3)."""
        return self.fixture_rot.T @ (self._ee_xmat @ self.goal_rot.T) @ self.fixture_rot

    # ------------------------------------------------------------------ monitoring
    # The episode's monitoring state lives in ``self.monitor`` (:class:`TaskMonitor`); these
    # properties keep the env's names for it.
    failure = _monitor_field("failure", "failure reason of the episode (:class:`FailureReason`)")
    failure_detail = _monitor_field("failure_detail", "what failed, when")
    max_force = _monitor_field("max_force", "largest low-passed |f| so far [N]")
    max_moment = _monitor_field("max_moment", "largest low-passed |m| so far [Nm]")
    collisions = _monitor_field("collisions", "logged :class:`CollisionEvent` s")
    first_collision = _monitor_field("first_collision", "the first unexpected contact or None")
    _physics_steps = _monitor_field("physics_steps", "physics steps since reset")
    _policy_steps = _monitor_field("policy_steps", "env steps since reset")
    _reached = _monitor_field("reached", "whether the goal was reached inside an env step")
    _wsum = _monitor_field("wsum", "sum of the wrench over this env step's physics steps in contact (6,)")
    _wn = _monitor_field("wn", "physics steps counted in this env step's wrench mean")
    _badqacc0 = _monitor_field("badqacc0", "MuJoCo's bad-qacc warning count at reset")

    def _unexpected_contacts(self) -> list[int]:
        """Indices of the current unexpected contacts (:meth:`TaskMonitor.unexpected_contacts`)."""
        return self.monitor.unexpected_contacts()

    def _reset_bookkeeping(self) -> None:
        self.monitor.reset()
        self.last_wrench = np.zeros(6)
        self._prev_depth = 0.0
        self._done = False

    def _monitor(self, _i: int) -> bool:
        """Called after every physics step; returns True to stop the episode now."""
        return self.monitor.after_step(_i)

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
        mon = self.monitor  # (the episode state; the env's properties of the same names read it)
        space = self.action_space
        a = np.asarray(action, dtype=np.float64)
        if a.shape != space.shape:
            raise ValueError(f"action must have shape {space.shape}, got {a.shape}")
        # max |a_i| is NaN / inf exactly when an entry is (compiled: cheaper than np.isfinite + all)
        finite = math.isfinite(abs_max(a)) if a.ndim == 1 else bool(np.all(np.isfinite(a)))
        if not finite:
            mon.failure = FailureReason.PHYSICS_INSTABILITY
            mon.failure_detail = "non-finite action"
            stop = True
        else:
            # = np.clip(a, low, high) for finite a (np.clip's dispatch costs more than the two ufuncs)
            self._apply_action(np.minimum(np.maximum(a, space.low), space.high))
            mon.wsum[:] = 0.0
            mon.wn = 0
            stop = self._run_physics(self.n_substeps)
        mon.policy_steps += 1
        success = False
        if mon.failure != FailureReason.PHYSICS_INSTABILITY:
            # (a failure is only ever set when the episode stops: collisions without
            # abort_on_collision are logged in info["collisions"], success is judged geometrically)
            # (the geometric check only without a failure: it is side-effect free)
            success = mon.failure == FailureReason.NONE and (mon.reached or self._is_success())
        terminated = bool((success and self.cfg.terminate_on_success) or stop)
        truncated = False
        if not terminated and mon.policy_steps >= self.max_policy_steps:
            truncated = True
            mon.failure = FailureReason.TIMEOUT
            mon.failure_detail = f"time limit {self.cfg.max_episode_time} s"
        reward = float(self._reward(success, mon.failure))
        self._done = terminated or truncated
        if terminated and not success:
            logger.warning(
                "%s: episode failed (%s): %s", type(self).__name__, mon.failure.value, mon.failure_detail
            )
        obs = self._get_obs()
        info = self._info(success)
        self._prev_depth = info["insertion_depth"]
        return obs, reward, terminated, truncated, info

    def _run_physics(self, n: int) -> bool:
        """Run ``n`` monitored physics steps; True when the episode must stop (failure)."""
        drv = self.driver
        if self.controller_every == 1:
            # the monitor's own method unless a task extends _monitor (the peg env's safety envelope)
            extended = type(self)._monitor is not AssemblyEnv._monitor
            drv.step(n, monitor=self._monitor if extended else self.monitor.after_step)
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
            math.isfinite(abs_max(d.qpos)) and math.isfinite(abs_max(d.qvel))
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
    #: the env's own episode fields in a snapshot (the monitor snapshots its state itself)
    _SNAP_ATTRS = ("_prev_depth", "_done", "_target_pos", "_target_quat")

    def snapshot(self) -> dict[str, Any]:
        """Copy of the full simulation + controller + episode state (for replays, see demonstrators)."""
        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        snap: dict[str, Any] = {k: getattr(self, k) for k in self._SNAP_ATTRS}
        snap["_monitor"] = self.monitor.snapshot()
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
        self.monitor.restore(snap["_monitor"])
        self.driver.set_control_state(snap["_control"])

    # ------------------------------------------------------------------ actions
    def holding_action(self) -> np.ndarray:
        """The action that keeps the current state: the current EE pose (``pose``, approaching gains,
        no feed-forward), zeros (``delta`` / ``joint_delta``), or the 25 N press into the part's
        insertion direction of seed 003's fixed-force baseline (``force``). Shape of the action space."""
        mode = self.cfg.action_mode
        if mode == "pose":
            p, q = self.driver.ee_pose()
            return np.concatenate([p, q, np.zeros(6), [0.0]])
        if mode == "force":
            return np.array([0.0, 0.0, 25.0, 0.0, 0.0])
        return np.zeros(self.action_space.shape)

    def _apply_action(self, a: np.ndarray) -> None:
        mode = self.cfg.action_mode
        if mode == "pose":
            q = a[3:7]
            n = math.sqrt(q.dot(q))  # = np.linalg.norm(q)
            q = self._target_quat if n < 1e-6 else q / n
            self._target_pos, self._target_quat = a[:3].copy(), q
            # k_pos linear in the phase, the other gains by the seed 000 rule (lfd_torch.impedance);
            # the gains of the last phase value are kept (a policy often repeats its phase)
            phase = float(a[13])
            if phase != self._phase_gains[0]:
                self._phase_gains = (phase, ImpedanceGains.at_phase(phase))
            self.driver.set_gains(self._phase_gains[1])
            # (a is finite and of the action space's shape: step checked it)
            self.driver.set_target(self._target_pos, q, a[7:13], checked=True)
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
        return self.driver.state_into(np.empty(33))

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
            "collisions": self.monitor.collision_dicts(),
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
