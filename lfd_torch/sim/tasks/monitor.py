"""Per-physics-step monitoring of an assembly episode: blow-ups, excessive force, unexpected contacts.

:class:`TaskMonitor` owns the monitoring state of one env (counters, failure, force filter, collision
events, the contact pairs touching now) and its snapshot; :class:`~lfd_torch.sim.tasks.base.AssemblyEnv`
calls :meth:`TaskMonitor.after_step` after every physics step. Checks, in this order:

1. physics blow-up: a non-finite or ``> max_velocity`` entry of ``qvel``, or MuJoCo's bad-``qacc``
   warning counter above its value at reset;
2. success every ``success_check_every`` physics steps (when ``terminate_on_success``);
3. with contacts: the F/T wrench (project convention) through a first-order low-pass of time
   constant ``force_filter_time``; ``|f|`` / ``|m|`` of the filtered wrench against the limits;
4. unexpected contacts: each contact's geom pair is looked up in a (ngeom, ngeom) table built once
   from the geom categories (robot, part, target feature, obstacle, other) -- robot touching
   anything but itself, the part touching an obstacle or an uncategorised geom, or the part touching
   a target feature while it is outside the task's assembly zone. An event is logged when a pair
   starts touching (not at every step of a sustained contact).

The common case costs two compiled calls per step (:mod:`lfd_torch.sim._kernels`: ``max |qvel|``,
then with contacts one call for the F/T wrench, the filter, the classification and -- for a task
that declares its zone as a :class:`FixtureZone` -- the zone check); Python runs only when something
is found.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from lfd_torch.sim import _kernels as _k
from lfd_torch.sim.tasks.scenes import SceneSpec

__all__ = [
    "FailureReason",
    "CollisionEvent",
    "FixtureZone",
    "TaskMonitor",
    "geom_categories",
    "pair_codes",
]

_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)

# geom categories for the collision classifier
OTHER, PART, ROBOT, TARGET, OBSTACLE = 0, 1, 2, 3, 4


class FailureReason(enum.StrEnum):
    """Why an episode failed (``info["failure_reason"]`` holds the string value)."""

    NONE = "none"
    UNEXPECTED_COLLISION = "unexpected_collision"
    EXCESSIVE_FORCE = "excessive_force"
    TIMEOUT = "timeout"
    PHYSICS_INSTABILITY = "physics_instability"
    #: the commanded pose left the task's safety envelope (peg-in-hole force mode)
    LEFT_WORKSPACE = "left_workspace"
    #: a joint's external torque left its safety range (snap-fit, seed 002 sec. III-C / IV-A-2)
    JOINT_TORQUE_LIMIT = "joint_torque_limit"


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


@dataclass(frozen=True)
class FixtureZone:
    """A task's assembly zone in the fixture frame, in a form the monitor checks in compiled code.

    A part-site position ``p`` (fixture frame) is in the zone when ``lo[i] < p[i] < hi[i]`` for each
    axis and ``hypot(p_x, p_y) < radius`` (strict, NaN outside). A task whose ``_in_assembly_zone``
    is this predicate returns it from ``_assembly_zone`` (bounds written with the same expressions,
    so both give the same answer; ``tests/sim/test_monitor.py`` checks it per task).

    :ivar lo / hi: bounds (3,) [m]; ``-inf`` / ``inf`` for none. :ivar radius: [m], ``inf`` for none.
    """

    lo: tuple[float, float, float] = (-math.inf, -math.inf, -math.inf)
    hi: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    radius: float = math.inf

    def __post_init__(self) -> None:
        if len(self.lo) != 3 or len(self.hi) != 3:
            raise ValueError(f"FixtureZone bounds must have 3 entries, got lo={self.lo}, hi={self.hi}")
        if any(math.isnan(float(x)) for x in (*self.lo, *self.hi, self.radius)):
            raise ValueError("FixtureZone bounds must not be NaN")

    def contains(self, p_fix: np.ndarray) -> bool:
        """The zone predicate in Python, for one fixture-frame point (3,)."""
        p = [float(x) for x in p_fix]
        box = all(self.lo[i] < p[i] < self.hi[i] for i in range(3))
        return bool(box and (self.radius == math.inf or math.hypot(p[0], p[1]) < self.radius))

    def as_array(self) -> np.ndarray:
        """The kernel's zone vector (:data:`lfd_torch.sim._kernels.ZONE_SIZE`,)."""
        return np.array([*self.lo, *self.hi, self.radius], dtype=np.float64)


def geom_categories(
    model: mujoco.MjModel, spec: SceneSpec, robot_geoms: np.ndarray, part_geoms: np.ndarray
) -> np.ndarray:
    """Category per geom (ngeom,) int8: target / obstacle by name prefix, then robot, then part."""
    cat = np.full(model.ngeom, OTHER, dtype=np.int8)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if any(name.startswith(p) for p in spec.target_prefixes):
            cat[g] = TARGET
        elif any(name.startswith(p) for p in spec.obstacle_prefixes):
            cat[g] = OBSTACLE
    cat[robot_geoms] = ROBOT
    cat[part_geoms] = PART
    return cat


def pair_codes(cat: np.ndarray) -> np.ndarray:
    """(ngeom, ngeom) int8 code of a contact between two geoms: 1 unexpected (the robot touching
    anything but itself; the part touching an obstacle or an uncategorised geom), 2 the part on a
    target feature (unexpected outside the assembly zone), 0 expected."""
    c1, c2 = cat[:, None], cat[None, :]
    robot = ((c1 == ROBOT) & (c2 != ROBOT)) | ((c2 == ROBOT) & (c1 != ROBOT))
    part = (c1 == PART) | (c2 == PART)
    other = np.where(c1 == PART, c2, c1)
    bad = robot | (part & ((other == OBSTACLE) | (other == OTHER)))
    target = part & (other == TARGET) & ~bad
    return np.where(bad, 1, np.where(target, 2, 0)).astype(np.int8)


@dataclass
class _Limits:
    max_velocity: float
    force_limit: float
    torque_limit: float
    success_check_every: int
    terminate_on_success: bool
    abort_on_collision: bool
    max_collision_events: int


class TaskMonitor:
    """Monitoring state and checks of one env's episodes (module docstring).

    :param model / data: the env's MuJoCo model and data.
    :param driver: the env's driver (``wrench_into(out)`` fills the F/T wrench, project convention;
        a driver with an ``ft_reader`` (:class:`~lfd_torch.sim.robot.wrench.FTReader`, the Panda's)
        has the same reading computed inside the compiled contact checks).
    :param cat: geom categories (:func:`geom_categories`).
    :param cfg: the env's :class:`~lfd_torch.sim.tasks.base.TaskConfig` (limits, filter, events; read
        once here, as the env reads its rates once).
    :param is_success: the task's success predicate.
    :param in_zone: whether the part is in the assembly zone (part site in the fixture frame, (3,)).
    :param part_in_fixture: the part site in the fixture frame, (3,).
    :param zone: ``in_zone`` as a :class:`FixtureZone` (then checked in compiled code, with the
        part-site view ``part_xpos`` (3,) and the frame of :meth:`set_fixture_frame`), or None.
    """

    #: the fields :meth:`snapshot` copies (every piece of episode state the monitor owns)
    STATE = (
        "physics_steps",
        "policy_steps",
        "collisions",
        "first_collision",
        "failure",
        "failure_detail",
        "max_force",
        "max_moment",
        "wf",
        "wf_active",
        "active_pairs",
        "wsum",
        "wn",
        "reached",
        "badqacc0",
    )

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        driver: Any,
        cat: np.ndarray,
        cfg: Any,
        is_success: Callable[[], bool],
        in_zone: Callable[[np.ndarray], bool],
        part_in_fixture: Callable[[], np.ndarray],
        zone: FixtureZone | None = None,
        part_xpos: np.ndarray | None = None,
    ) -> None:
        self.model, self.data, self.driver = model, data, driver
        self.cat = cat
        self.codes = pair_codes(cat)
        self.lim = _Limits(
            float(cfg.max_velocity),
            float(cfg.force_limit),
            float(cfg.torque_limit),
            int(cfg.success_check_every),
            bool(cfg.terminate_on_success),
            bool(cfg.abort_on_collision),
            int(cfg.max_collision_events),
        )
        tau = float(cfg.force_filter_time)
        self.alpha = 1.0 if tau <= 0 else min(1.0, model.opt.timestep / tau)
        self._is_success, self._in_zone, self._part_in_fixture = is_success, in_zone, part_in_fixture
        self._qvel = data.qvel  # views into MjData: valid for its lifetime
        self._warnings = data.warning.number
        self._w = np.zeros(6)
        self._stats = np.zeros(2)
        self._dicts: dict[int, tuple[CollisionEvent, dict[str, Any]]] = {}
        self._code_buf = np.zeros(64, dtype=np.int8)
        if zone is not None and part_xpos is None:
            raise ValueError("a FixtureZone needs the part site's position view part_xpos")
        self._zone = None if zone is None else zone.as_array()
        self._part_xpos = part_xpos
        self._frame = np.zeros(12)
        self._frame[3::4] = 1.0  # identity rotation until set_fixture_frame
        # the compiled contact path needs the Panda's F/T views (the floating carrier sums contacts) and
        # classifies contacts itself: a subclass with its own classification (``unexpected_contacts``,
        # e.g. the insert-and-rotate task's contacts allowed by phase) keeps the Python path
        ft = getattr(driver, "ft_reader", None)
        own_rules = type(self).unexpected_contacts is not TaskMonitor.unexpected_contacts
        self._ft_args = None if ft is None or own_rules else ft.kernel_args()
        self.reset()

    def set_fixture_frame(self, pos: np.ndarray, rot: np.ndarray) -> None:
        """The fixture frame of the zone check: position (3,), world-from-fixture rotation (3, 3)."""
        self._frame[:3] = pos
        self._frame[3:] = np.asarray(rot, dtype=np.float64).reshape(9)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start a new episode (counters, failure, filter, events); call after ``mj_resetData``."""
        self.physics_steps = 0
        self.policy_steps = 0
        self.collisions: list[CollisionEvent] = []
        if len(getattr(self, "_dicts", ())) > 4096:
            self._dicts.clear()
        self.first_collision: CollisionEvent | None = None
        self.failure = FailureReason.NONE
        self.failure_detail = ""
        self.max_force = 0.0
        self.max_moment = 0.0
        self.wf = np.zeros(6)
        self.wf_active = False
        self.active_pairs: set[tuple[int, int]] = set()
        self.wsum = np.zeros(6)
        self.wn = 0
        self.reached = False
        self.badqacc0 = 0

    def snapshot(self) -> dict[str, Any]:
        """Copy of every field in :attr:`STATE` (arrays, lists and sets copied)."""
        return {k: _copy(getattr(self, k)) for k in self.STATE}

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a :meth:`snapshot` (copies again: the snapshot can be restored many times)."""
        for k in self.STATE:
            v = snap[k]
            if isinstance(v, np.ndarray):
                getattr(self, k)[:] = v
            else:
                setattr(self, k, _copy(v))

    # ------------------------------------------------------------------ per step
    def after_step(self, _i: int = 0) -> bool:
        """The checks of one physics step (module docstring); True to stop the episode now."""
        self.physics_steps += 1
        lim = self.lim
        vmax = _k.abs_max(self._qvel)
        if not vmax <= lim.max_velocity or self._warnings[_BADQACC] > self.badqacc0:  # (NaN: not <=)
            self.failure = FailureReason.PHYSICS_INSTABILITY
            self.failure_detail = f"max |qvel| = {vmax:.3g} at t = {self.data.time:.4f} s"
            return True
        every = lim.success_check_every
        if every > 0 and lim.terminate_on_success and self.physics_steps % every == 0 and self._is_success():
            self.reached = True
            return True
        self.wn += 1
        if self.data.ncon == 0:
            if self.wf_active:
                self.wf_active = _k.decay_filter(self.wf, self.alpha)
            return False
        if self._ft_args is not None:
            return self._contact_checks()
        w = self.driver.wrench_into(self._w)
        if not _k.filter_wrench(w, self.wf, self.wsum, self.alpha, self._stats):
            return self._non_finite_wrench()
        if self._force_checks():
            return True
        return self._collision_checks(self.unexpected_contacts())

    def _contact_checks(self) -> bool:
        """The contact part of :meth:`after_step` in one compiled call (Panda F/T views)."""
        n = self.data.ncon
        codes = self._code_buf
        if n > codes.shape[0]:
            codes = self._code_buf = np.zeros(2 * n, dtype=np.int8)
        zone = self._zone
        r = _k.contact_checks(
            *self._ft_args, self._w, self.wf, self.wsum, self.alpha, self._stats,
            self.data.contact.geom, self.codes, codes,
            _NO_ZONE if zone is None else zone, self._frame if zone is None else self._part_xpos,
            self._frame,
        )  # fmt: skip
        if r < 0:
            return self._non_finite_wrench()
        if self._force_checks():
            return True
        if r & 2 and zone is None and not self._in_zone(self._part_in_fixture()):
            r |= 4  # (the task's zone predicate in Python)
        if r & 4:
            return self._collision_checks([int(i) for i in np.flatnonzero(codes[:n])])
        if r & 1:
            return self._collision_checks([int(i) for i in np.flatnonzero(codes[:n] == 1)])
        return self._collision_checks([])

    def _non_finite_wrench(self) -> bool:
        self.failure = FailureReason.PHYSICS_INSTABILITY
        self.failure_detail = f"non-finite wrench at t = {self.data.time:.4f} s"
        return True

    def _force_checks(self) -> bool:
        """Peak and limit checks of the filtered wrench (in ``_stats``); True on excessive force."""
        self.wf_active = True
        lim = self.lim
        f, mo = float(self._stats[0]), float(self._stats[1])
        if f > self.max_force:
            self.max_force = f
        if mo > self.max_moment:
            self.max_moment = mo
        if f > lim.force_limit or mo > lim.torque_limit:
            self.failure = FailureReason.EXCESSIVE_FORCE
            self.failure_detail = f"|f| = {f:.1f} N, |m| = {mo:.2f} Nm at t = {self.data.time:.4f} s"
            return True
        return False

    def _collision_checks(self, bad: list[int]) -> bool:
        if not bad:
            if self.active_pairs:
                self.active_pairs = set()
            return False
        return self._log_collisions(bad)

    def unexpected_contacts(self) -> list[int]:
        """Indices of the current contacts that are unexpected (module docstring, item 4)."""
        n = self.data.ncon
        if n == 0:
            return []
        codes = self._code_buf
        if n > codes.shape[0]:
            codes = self._code_buf = np.zeros(2 * n, dtype=np.int8)
        flags = _k.classify_contacts(self.data.contact.geom, self.codes, codes)
        if flags & 2:
            zone = self._zone
            if zone is None:
                outside = not self._in_zone(self._part_in_fixture())
            else:
                outside = not _k.in_fixture_zone(zone, self._part_xpos, self._frame)
            if outside:
                return [int(i) for i in np.flatnonzero(codes[:n])]
        if not flags & 1:
            return []
        return [int(i) for i in np.flatnonzero(codes[:n] == 1)]

    def collision_dicts(self) -> list[dict[str, Any]]:
        """``[e.as_dict() for e in collisions]`` as new dicts (``asdict`` runs once per event: the envs
        report every event in every step's ``info``)."""
        out = []
        for e in self.collisions:
            hit = self._dicts.get(id(e))
            if hit is None or hit[0] is not e:
                hit = self._dicts[id(e)] = (e, e.as_dict())
            out.append(dict(hit[1]))
        return out

    def _log_collisions(self, bad: list[int]) -> bool:
        geoms = self.data.contact.geom
        pairs = {(int(geoms[i, 0]), int(geoms[i, 1])): i for i in bad}
        if pairs.keys() - self.active_pairs:
            # an event when a pair starts touching (not at every step of a sustained contact)
            for pair, i in pairs.items():
                if pair in self.active_pairs:
                    continue
                ev = self.record_collision(i)
                if self.first_collision is None:
                    self.first_collision = ev
                if len(self.collisions) < self.lim.max_collision_events:
                    self.collisions.append(ev)
        self.active_pairs = set(pairs)
        if self.lim.abort_on_collision:
            self.failure = FailureReason.UNEXPECTED_COLLISION
            ev = self.first_collision
            assert ev is not None
            self.failure_detail = f"{ev.geom1} / {ev.geom2} at t = {ev.time:.4f} s (step {ev.policy_step})"
            return True
        return False

    def record_collision(self, i: int) -> CollisionEvent:
        """The :class:`CollisionEvent` of contact ``i`` now."""
        m, d = self.model, self.data
        con = d.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])

        def nm(obj: mujoco.mjtObj, k: int) -> str:
            return mujoco.mj_id2name(m, obj, k) or f"#{k}"

        return CollisionEvent(
            physics_step=self.physics_steps,
            policy_step=self.policy_steps,
            time=float(d.time),
            geom1=nm(mujoco.mjtObj.mjOBJ_GEOM, g1),
            geom2=nm(mujoco.mjtObj.mjOBJ_GEOM, g2),
            body1=nm(mujoco.mjtObj.mjOBJ_BODY, b1),
            body2=nm(mujoco.mjtObj.mjOBJ_BODY, b2),
            position=tuple(float(x) for x in con.pos),
            penetration=float(max(0.0, -con.dist)),
        )


#: the compiled call's zone argument when the task has none (its zone check then runs in Python)
_NO_ZONE = np.zeros(0)


def _copy(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, list):
        return list(v)
    if isinstance(v, set):
        return set(v)
    return v
