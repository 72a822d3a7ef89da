"""Evaluation conditions: a registry of named episode distributions, each a list of episode specs.

An :class:`EpisodeSpec` fixes everything an episode needs before the method sees it: the env reset's
seed and ``options`` (generic: whatever the task's ``reset`` accepts) and a JSON-able description that
goes into the record's extras. Specs depend only on the run seed and the config, never on the
method, so every method of a seed meets the same episodes.

A condition is a builder registered under its name (:func:`register_condition`); it gets a
:class:`ConditionRequest` (the env, the demonstrations if any, the run seed and the settings: the
``eval`` config's fields plus ``eval.condition_params[name]``) and returns the specs. A later task
registers its own, e.g. the peg's initial angular error::

    @register_condition("peg_angle")
    def _peg_angle(req: ConditionRequest) -> list[EpisodeSpec]:
        a = float(req.settings["angle_deg"])
        return [EpisodeSpec("peg_angle", i, req.run_seed * 1000 + i,
                            {"initial_error": {"lateral": (0.0, 0.0), "angle_deg": a}}, {"angle_deg": a})
                for i in range(int(req.settings["n_episodes"]))]

The PCB task's conditions (seed 000), registered here:

* ``retrieval`` -- the demonstrations' own frames (seed 000 Table 1): episode ``i`` starts at
  demonstration ``i``'s measured initial pose with its goal.
* ``novel_initial`` -- new initial poses, goal fixed at the nominal case pose (seed 000 Table 2; the
  paper used 4). The poses are drawn from the PCB env's start distribution (the demonstrator's, so
  they are *in* distribution but not demonstrated): relative to the case, x in [-0.17, -0.07] m, y in
  [-0.13, 0.13] m, z in [0.10, 0.22] m (re-drawn within 7 cm of the camera post), yaw uniform in
  +-30 deg, tilt uniform in [0, 12] deg about a random horizontal axis; seeds
  ``novel_seed + 10_000 * run_seed + i`` (disjoint from the demonstrator's seeds).
The peg-in-hole's conditions (seed 003 sec. 5.1-5.2), registered here too:

* ``angular_error`` -- the initial angular error on a grid (seed 003's success against the initial
  angular error, 0-6 deg): for each of ``angles_deg`` (default 0..6 deg), ``episodes_per_angle``
  episodes (default 20) tilted by that angle about a random horizontal axis, with a random lateral
  start error uniform in the disc of radius ``lateral_error`` (default 0.1 mm, sec. 5.1; the env's own
  start distribution); seeds ``novel_seed + 10_000 * run_seed + 100 * angle index + i``. The episodes
  are interleaved (episode ``k`` has angle ``angles_deg[k % len(angles_deg)]``), so the first few that
  a run keeps for its plots cover the angles. The records carry ``angle_deg`` / ``axis_deg`` /
  ``lateral`` and the group ``"<angle> deg"`` in their extras.
* ``peg_start`` -- ``n_episodes`` (default 10) starts drawn from the env's own start distribution
  (+-0.1 mm lateral, +-4 deg; the training distribution), seeds
  ``novel_seed + 10_000 * run_seed + 50_000 + i``.

A spec whose ``description`` has a ``"group"`` (e.g. ``"4 deg"``) is shown by the compare step as its
own row, ``<condition> (<group>)``.

* ``novel_goal`` -- the case moved uniformly by +-``goal_offset_xy`` (2 cm) in x and y and rotated by
  +-``goal_yaw_deg`` (15 deg) about z (the env's ``randomize_goal`` ranges), with an initial pose
  drawn as above relative to the moved case.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfd_torch.data import DemonstrationSet

__all__ = [
    "ConditionRequest",
    "EpisodeSpec",
    "fixture_from_goal",
    "make_episode_specs",
    "register_condition",
    "registered_conditions",
]


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to roll out.

    :ivar condition: the condition's name. :ivar episode: index within the condition.
    :ivar seed: seed of the env reset (e.g. start-pose draw and IK restarts).
    :ivar options: ``env.reset(options=...)`` (tuples of floats, not arrays, so specs compare by
        value), e.g. the PCB task's ``{"goal": ((x, y, z), yaw), "initial_pose": ((x, y, z), (w, x, y, z))}``.
    :ivar description: JSON-able values copied into the record's extras (e.g. ``fixture_position``).
    """

    condition: str
    episode: int
    seed: int
    options: Mapping[str, Any] = field(default_factory=dict)
    description: Mapping[str, Any] = field(default_factory=dict)

    def reset_options(self) -> dict[str, Any]:
        """``env.reset(options=...)`` for this episode (a fresh dict)."""
        return dict(self.options)


@dataclass(frozen=True)
class ConditionRequest:
    """What a condition builder gets.

    :ivar env: the (unwrapped) task env (builders may reset it to read the task's frames).
    :ivar demos: the experiment's demonstrations, or None.
    :ivar run_seed: the run seed. :ivar settings: the eval config's values and the condition's params.
    """

    env: Any
    demos: DemonstrationSet | None
    run_seed: int
    settings: Mapping[str, Any]

    def need(self, *names: str) -> tuple[Any, ...]:
        """The settings ``names``; raises ``KeyError`` naming the first missing one."""
        missing = [n for n in names if n not in self.settings]
        if missing:
            raise KeyError(f"condition settings miss {missing} (eval config or eval.condition_params)")
        return tuple(self.settings[n] for n in names)


ConditionBuilder = Callable[[ConditionRequest], list[EpisodeSpec]]

_REGISTRY: dict[str, ConditionBuilder] = {}


def register_condition(name: str, builder: ConditionBuilder | None = None) -> Any:
    """Register ``builder`` as condition ``name`` (also usable as a decorator).

    :raises ValueError: ``name`` is taken by another builder.
    """

    def add(fn: ConditionBuilder) -> ConditionBuilder:
        old = _REGISTRY.get(name)
        if old is not None and old is not fn:
            raise ValueError(
                f"condition {name!r} is already registered ({old.__module__}.{old.__qualname__})"
            )
        _REGISTRY[name] = fn
        return fn

    return add if builder is None else add(builder)


def registered_conditions() -> tuple[str, ...]:
    """Names of the registered conditions, in registration order."""
    return tuple(_REGISTRY)


def make_episode_specs(
    condition: str,
    *,
    env: Any,
    demos: DemonstrationSet | None = None,
    run_seed: int,
    **settings: Any,
) -> list[EpisodeSpec]:
    """The episodes of ``condition`` (a registered name) for ``run_seed``.

    :param settings: the condition's settings (for the PCB conditions: ``n_retrieval``,
        ``n_novel_initial``, ``n_novel_goal``, ``goal_offset_xy``, ``goal_yaw_deg``, ``novel_seed``).
    :raises ValueError: unknown condition.
    """
    builder = _REGISTRY.get(condition)
    if builder is None:
        raise ValueError(f"unknown condition {condition!r}; registered: {list(_REGISTRY)}")
    return builder(ConditionRequest(env, demos, int(run_seed), dict(settings)))


def _floats(x: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(x, float).reshape(-1))


def _pcb_spec(
    condition: str,
    episode: int,
    seed: int,
    fixture_pos: Any,
    fixture_yaw: float,
    initial: tuple[Any, Any] | None = None,
) -> EpisodeSpec:
    options: dict[str, Any] = {"goal": (_floats(fixture_pos), float(fixture_yaw))}
    if initial is not None:
        options["initial_pose"] = (_floats(initial[0]), _floats(initial[1]))
    desc = {"fixture_position": list(_floats(fixture_pos)), "fixture_yaw": float(fixture_yaw)}
    return EpisodeSpec(condition, episode, seed, options, desc)


def fixture_from_goal(
    env, goal_position: np.ndarray, goal_quaternion: np.ndarray
) -> tuple[np.ndarray, float]:
    """Case pose (position, yaw) whose EE goal pose is ``(goal_position, goal_quaternion)``.

    Inverts ``AssemblyEnv.set_goal`` (goal quaternion = fixture yaw * EE_DOWN, goal position = fixture
    position + a yaw-dependent offset); leaves the env's goal as it found it.
    """
    from lfd_torch.sim.tasks.base import EE_DOWN, quat_conj, quat_mul, quat_to_mat

    qf = quat_mul(np.asarray(goal_quaternion, float), quat_conj(EE_DOWN))
    r = quat_to_mat(qf)
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    old = (env.fixture_pos.copy(), float(np.arctan2(env.fixture_rot[1, 0], env.fixture_rot[0, 0])))
    env.set_goal(old[0], yaw)
    offset = env.goal_pos - env.fixture_pos
    env.set_goal(*old)
    return np.asarray(goal_position, float) - offset, yaw


def _nominal_fixture(env) -> tuple[np.ndarray, float]:
    """The case pose of an env built with ``randomize_goal=False`` (its reset keeps the nominal pose)."""
    if getattr(env.cfg, "randomize_goal", False):
        raise ValueError("the rollout env must have randomize_goal=False (conditions set the goal)")
    env.reset(seed=0)
    return env.fixture_pos.copy(), 0.0


def _prepared(env: Any) -> Any:
    if not hasattr(env, "fixture_pos"):
        env.reset(seed=0)  # the env's frames exist after a first reset
    return env


@register_condition("retrieval")
def _retrieval(req: ConditionRequest) -> list[EpisodeSpec]:
    """The demonstrations' own frames (module docstring)."""
    env = _prepared(req.env)
    if req.demos is None:
        raise ValueError("the retrieval condition needs demonstrations (the experiment has none)")
    (n_retrieval, novel_seed) = req.need("n_retrieval", "novel_seed")
    demos = req.demos
    n = len(demos) if n_retrieval is None else min(int(n_retrieval), len(demos))
    specs = []
    for i in range(n):
        d = demos[i]
        fpos, fyaw = fixture_from_goal(env, d.goal_pose.position.numpy(), d.goal_pose.quaternion.numpy())
        initial = (d.initial_pose.position.tolist(), d.initial_pose.quaternion.tolist())
        specs.append(_pcb_spec("retrieval", i, novel_seed + 10_000 * req.run_seed + i, fpos, fyaw, initial))
    return specs


@register_condition("novel_initial")
def _novel_initial(req: ConditionRequest) -> list[EpisodeSpec]:
    """New initial poses from the env's start distribution, nominal goal (module docstring)."""
    env = _prepared(req.env)
    (n, novel_seed) = req.need("n_novel_initial", "novel_seed")
    base = novel_seed + 10_000 * req.run_seed
    fpos, fyaw = _nominal_fixture(env)
    return [_pcb_spec("novel_initial", i, base + 1000 + i, fpos, fyaw) for i in range(int(n))]


@register_condition("novel_goal")
def _novel_goal(req: ConditionRequest) -> list[EpisodeSpec]:
    """The case moved and rotated, initial poses drawn relative to it (module docstring)."""
    env = _prepared(req.env)
    n, off_xy, yaw_deg, novel_seed = req.need("n_novel_goal", "goal_offset_xy", "goal_yaw_deg", "novel_seed")
    base = novel_seed + 10_000 * req.run_seed
    rng = np.random.default_rng(base + 7)
    fpos0, _ = _nominal_fixture(env)
    specs = []
    for i in range(int(n)):
        off = rng.uniform(-off_xy, off_xy, size=2)
        yaw = float(np.radians(rng.uniform(-yaw_deg, yaw_deg)))
        fpos = fpos0 + np.array([off[0], off[1], 0.0])
        specs.append(_pcb_spec("novel_goal", i, base + 5000 + i, fpos, yaw))
    return specs


@register_condition("angular_error")
def _angular_error(req: ConditionRequest) -> list[EpisodeSpec]:
    """The peg started at a grid of initial angular errors (module docstring).

    :raises ValueError: an angle outside [0, 90) deg, fewer than 1 episode per angle, or a negative
        ``lateral_error``.
    """
    s = req.settings
    angles = [float(a) for a in s.get("angles_deg", (0, 1, 2, 3, 4, 5, 6))]
    n = int(s.get("episodes_per_angle", 20))
    lateral = float(s.get("lateral_error", 1e-4))
    novel_seed = int(s.get("novel_seed", 100_000))
    if not angles or any(not 0.0 <= a < 90.0 for a in angles):
        raise ValueError(
            f"eval.condition_params.angular_error.angles_deg must be in [0, 90) deg, got {angles}"
        )
    if n < 1:
        raise ValueError(f"eval.condition_params.angular_error.episodes_per_angle must be >= 1, got {n}")
    if not lateral >= 0.0:
        raise ValueError(f"eval.condition_params.angular_error.lateral_error must be >= 0 m, got {lateral}")
    base = novel_seed + 10_000 * req.run_seed
    rngs = [np.random.default_rng([base, j]) for j in range(len(angles))]
    specs = []
    for i in range(n):  # interleaved: episodes 0..A-1 are one per angle (the plots keep the first few)
        for j, angle in enumerate(angles):
            rng = rngs[j]
            r = lateral * np.sqrt(rng.uniform())
            phi = rng.uniform(0.0, 2.0 * np.pi)
            err = {
                "lateral": (float(r * np.cos(phi)), float(r * np.sin(phi))),
                "angle_deg": angle,
                "axis_deg": float(rng.uniform(0.0, 360.0)),
            }
            desc = {**err, "lateral": list(err["lateral"]), "group": f"{angle:g} deg"}
            specs.append(
                EpisodeSpec("angular_error", len(specs), base + 100 * j + i, {"initial_error": err}, desc)
            )
    return specs


@register_condition("peg_start")
def _peg_start(req: ConditionRequest) -> list[EpisodeSpec]:
    """Starts from the peg env's own start distribution (module docstring)."""
    n = int(req.settings.get("n_episodes", 10))
    if n < 1:
        raise ValueError(f"eval.condition_params.peg_start.n_episodes must be >= 1, got {n}")
    base = int(req.settings.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 50_000
    return [EpisodeSpec("peg_start", i, base + i) for i in range(n)]


# The snap-fit's conditions (seed 002 sec. IV-C), registered here with the others: ``snap_start`` --
# ``n_episodes`` (default 20) starts from the env's own distribution (the contact start after a
# +-2 mm / +-3 deg placement: the training one), seeds ``novel_seed + 10_000 * run_seed + 60_000 + i``;
# ``snap_positions`` -- Table 1's base positions: the base moved by each of ``offsets`` (x, y) [m]
# (default three: (0, 0), (0.02, -0.015), (-0.02, 0.02)), ``episodes_per_position`` each (default
# 20), interleaved, group ``"position <j>"``, seeds ``novel_seed + 10_000 * run_seed + 70_000 +
# 1000 * j + i``.


@register_condition("snap_start")
def _snap_start(req: ConditionRequest) -> list[EpisodeSpec]:
    """Starts from the snap-fit env's own distribution (see above)."""
    n = int(req.settings.get("n_episodes", 20))
    if n < 1:
        raise ValueError(f"eval.condition_params.snap_start.n_episodes must be >= 1, got {n}")
    base = int(req.settings.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 60_000
    return [EpisodeSpec("snap_start", i, base + i) for i in range(n)]


@register_condition("snap_positions")
def _snap_positions(req: ConditionRequest) -> list[EpisodeSpec]:
    """Table 1's base positions (see above).

    :raises ValueError: no offsets, an offset that is not (x, y), or fewer than 1 episode per position.
    """
    s = req.settings
    default = ((0.0, 0.0), (0.02, -0.015), (-0.02, 0.02))
    offsets = [tuple(float(v) for v in o) for o in s.get("offsets", default)]
    n = int(s.get("episodes_per_position", 20))
    if not offsets or any(len(o) != 2 for o in offsets):
        raise ValueError(f"eval.condition_params.snap_positions.offsets must be (x, y) pairs, got {offsets}")
    if n < 1:
        raise ValueError(f"eval.condition_params.snap_positions.episodes_per_position must be >= 1, got {n}")
    f0 = np.asarray(req.env.spec_scene.fixture_pos, float)
    base = int(s.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 70_000
    specs = []
    for i in range(n):
        for j, (dx, dy) in enumerate(offsets):
            pos = _floats(f0 + np.array([dx, dy, 0.0]))
            desc = {"base_offset": [dx, dy], "group": f"position {j + 1}"}
            seed = base + 1000 * j + i
            specs.append(EpisodeSpec("snap_positions", len(specs), seed, {"goal": (pos, 0.0)}, desc))
    return specs


# seed 004's trunk conditions (trunk_retrieval, trunk_novel) register themselves on import
from lfd_torch.sim.trunk import conditions as _trunk_conditions  # noqa: E402,F401


# ---------------------------------------------------------------------------------- insert and rotate
def insert_rotate_specs(
    env: Any, condition: str, n: int, base_seed: int, *, joint3: float | None = None
) -> list[EpisodeSpec]:
    """``n`` starts of the insert-and-rotate task (seed 001): the env's start distribution (its
    ``start_center`` +- ``start_box``, lug yaw ``-lock_deg`` +- ``start_yaw_deg``), reset seeds
    ``base_seed + i``, each turned into ``initial_joints`` with joint 3 at ``joint3`` (the teacher's
    fixed value; default 0, :data:`~lfd_torch.sim.robot.panda.Q_HOME`'s), so an episode starts as the
    joint-3-fixed demonstrations do. Leaves the env reset to the last start."""
    from lfd_torch.sim.insert_rotate_teacher import InsertRotateTeacher

    if int(n) < 0:
        raise ValueError(f"the number of insert-and-rotate episodes must be >= 0, got {n}")
    teacher = InsertRotateTeacher(env, joint3=joint3)
    specs = []
    for i in range(int(n)):
        seed = int(base_seed) + i
        env.reset(seed=seed)
        tip, yaw = env.part_in_fixture().copy(), env.lug_angle()
        q = teacher.start_joints(tip, yaw)
        desc = {"start_tip": [float(v) for v in tip], "start_yaw_deg": float(np.degrees(yaw))}
        specs.append(EpisodeSpec(condition, i, seed, {"initial_joints": _floats(q)}, desc))
    return specs


@register_condition("insert_rotate_start")
def _insert_rotate_start(req: ConditionRequest) -> list[EpisodeSpec]:
    """Seed 001's task at the demonstrated receptacle pose from ``n_episodes`` (default 10) starts of
    the env's start distribution (:func:`insert_rotate_specs`), seeds
    ``novel_seed + 10_000 * run_seed + 60_000 + i`` (apart from the teacher's and the training starts)."""
    n = int(req.settings.get("n_episodes", 10))
    if n < 1:
        raise ValueError(f"eval.condition_params.insert_rotate_start.n_episodes must be >= 1, got {n}")
    base = int(req.settings.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 60_000
    return insert_rotate_specs(req.env, "insert_rotate_start", n, base)


@register_condition("insert_rotate_novel_target")
def _insert_rotate_novel_target(req: ConditionRequest) -> list[EpisodeSpec]:
    """Seed 001's task with the receptacle moved (the TP-GMM extension of sec. III-B's last paragraph).

    ``n_episodes`` (default 50) novel target poses: the receptacle (the fixture body; the platform
    stays) moved uniformly by +-``offset_xy`` (default 0.03 m) in x and y on the platform and turned
    by a uniform +-``yaw_deg`` (default 30 deg) about z. Limits: the receptacle (outer radius 30 mm)
    stays >= 20 mm inside the platform's 80 mm half-width; 30 deg is the lock rotation itself. The
    robot starts where it starts for the demonstrated target (:func:`insert_rotate_specs` at the
    nominal receptacle pose, joint 3 at 0), so the start relative to the target changes too. Seeds
    ``novel_seed + 10_000 * run_seed + 80_000 + i`` (starts) and ``... + 80_007`` (the target draws).
    The records carry ``target_offset`` [m] and ``target_yaw_deg``.

    :raises ValueError: fewer than 1 episode, a negative offset or a yaw outside [0, 90) deg.
    """
    s = req.settings
    n = int(s.get("n_episodes", 50))
    off = float(s.get("offset_xy", 0.03))
    yaw_deg = float(s.get("yaw_deg", 30.0))
    if n < 1:
        raise ValueError(f"eval.condition_params.insert_rotate_novel_target.n_episodes must be >= 1, got {n}")
    if not off >= 0.0:
        raise ValueError(
            f"eval.condition_params.insert_rotate_novel_target.offset_xy must be >= 0 m, got {off}"
        )
    if not 0.0 <= yaw_deg < 90.0:
        raise ValueError(
            f"eval.condition_params.insert_rotate_novel_target.yaw_deg must be in [0, 90) deg, got {yaw_deg}"
        )
    base = int(s.get("novel_seed", 100_000)) + 10_000 * req.run_seed + 80_000
    starts = insert_rotate_specs(req.env, "insert_rotate_novel_target", n, base)
    rng = np.random.default_rng(base + 7)
    f0 = np.asarray(req.env.spec_scene.fixture_pos, float)
    specs = []
    for sp in starts:
        d = rng.uniform(-off, off, size=2)
        yaw = float(np.radians(rng.uniform(-yaw_deg, yaw_deg)))
        pos = _floats(f0 + np.array([d[0], d[1], 0.0]))
        desc = {
            **sp.description,
            "target_offset": [float(d[0]), float(d[1])],
            "target_yaw_deg": float(np.degrees(yaw)),
        }
        specs.append(EpisodeSpec(sp.condition, sp.episode, sp.seed, {**sp.options, "goal": (pos, yaw)}, desc))
    return specs
