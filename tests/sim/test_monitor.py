"""The task monitor (``lfd_torch.sim.tasks.monitor``): its snapshot covers all of its state, restoring
replays an episode exactly, and the vectorised contact classification applies the per-pair rule."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_torch.sim.tasks import PegInHoleEnv

#: every piece of monitoring state an env exposes (names on the env)
MONITOR_FIELDS = (
    "_physics_steps",
    "_policy_steps",
    "collisions",
    "first_collision",
    "failure",
    "failure_detail",
    "max_force",
    "max_moment",
    "_wf",
    "_wf_active",
    "_active_pairs",
    "_wsum",
    "_wn",
    "_reached",
    "_badqacc0",
)


def _field(env, name):
    m = getattr(env, "monitor", None)
    if m is not None and not hasattr(env, name):  # names kept only on the monitor
        name = {"_wf": "wf", "_wf_active": "wf_active", "_active_pairs": "active_pairs"}[name]
        env = m
    v = getattr(env, name)
    return v.copy() if isinstance(v, np.ndarray) else (list(v) if isinstance(v, list) else v)


def _pressed_env() -> PegInHoleEnv:
    env = PegInHoleEnv(max_episode_time=20.0)
    env.reset(seed=3, options={"initial_error": {"angle_deg": 6.0}})
    for _ in range(3):  # jammed in the bore: contacts, filtered force, wrench sums
        env.step(np.array([0.0, 0.0, 25.0, 0.0, 0.0]))
    return env


def test_snapshot_restores_every_monitor_field() -> None:
    """Issue 10: the hand-kept snapshot list missed ``_badqacc0`` and ``_wsum``."""
    env = _pressed_env()
    before = {k: _field(env, k) for k in MONITOR_FIELDS}
    snap = env.snapshot()
    env.step(np.array([1.0, -2.0, 28.0, 0.1, 0.0]))
    env._badqacc0 = before["_badqacc0"] + 5
    env._wsum[:] += 1.0
    env._wn += 3
    env.restore(snap)
    after = {k: _field(env, k) for k in MONITOR_FIELDS}
    for k in MONITOR_FIELDS:
        b, a = before[k], after[k]
        same = np.array_equal(a, b) if isinstance(b, np.ndarray) else a == b
        assert same, f"{k} not restored: {a!r} (snapshot had {b!r})"


def test_restore_replays_the_episode_exactly() -> None:
    env = _pressed_env()
    snap = env.snapshot()
    env.action_space.seed(0)
    actions = [env.action_space.sample() if i % 2 else np.array([0, 0, 25.0, 0, 0]) for i in range(3)]
    runs = []
    for _ in range(2):
        env.restore(snap)
        infos = []
        for a in actions:  # up to the end of the episode (random actions may leave the safety envelope)
            *_, terminated, truncated, info = env.step(a)
            infos.append(info)
            if terminated or truncated:
                break
        runs.append(infos)
    for i0, i1 in zip(*runs, strict=True):
        assert np.array_equal(i0["wrench_mean"], i1["wrench_mean"])
        assert i0["max_force"] == i1["max_force"] and i0["collisions"] == i1["collisions"]
        assert i0["time"] == i1["time"] and i0["failure_reason"] == i1["failure_reason"]


@pytest.mark.parametrize("seed", range(3))
def test_pair_table_applies_the_per_contact_rule(seed: int) -> None:
    """The (ngeom, ngeom) code table equals the rule written per contact (robot touching anything
    but itself; part on an obstacle or an uncategorised geom; part on a target feature)."""
    from lfd_torch.sim.tasks.monitor import OBSTACLE, OTHER, PART, ROBOT, TARGET, pair_codes

    cat = np.random.default_rng(seed).integers(0, 5, size=40).astype(np.int8)
    codes = pair_codes(cat)
    for g1 in range(cat.size):
        for g2 in range(cat.size):
            c1, c2 = cat[g1], cat[g2]
            robot = (c1 == ROBOT) != (c2 == ROBOT)
            part = PART in (c1, c2)
            other = c2 if c1 == PART else c1
            bad = robot or (part and other in (OBSTACLE, OTHER))
            want = 1 if bad else (2 if part and other == TARGET else 0)
            assert codes[g1, g2] == want, (c1, c2)


def _zone_probe_points(env, rng: np.random.Generator) -> np.ndarray:
    """Fixture-frame points around the task's zone: random, and 1e-9 m inside / outside each bound."""
    zone = env._assembly_zone()
    pts = [rng.uniform(-0.08, 0.08, size=(400, 3))]
    for i in range(3):
        for b in (zone.lo[i], zone.hi[i]):
            if np.isfinite(b):
                p = rng.uniform(-0.01, 0.01, size=(40, 3))
                p[:, i] = b + rng.choice([-1e-9, 1e-9], size=40)
                pts.append(p)
    if np.isfinite(zone.radius):
        ang = rng.uniform(0, 2 * np.pi, size=80)
        r = zone.radius + rng.choice([-1e-9, 1e-9], size=80)
        pts.append(np.stack([r * np.cos(ang), r * np.sin(ang), rng.uniform(-0.02, 0.02, 80)], axis=1))
    return np.concatenate(pts)


@pytest.mark.parametrize("task", ["PCBInsertionEnv", "PegInHoleEnv", "SnapFitEnv"])
def test_compiled_zone_check_agrees_with_the_task_predicate(task: str) -> None:
    """The monitor's compiled zone (the task's ``FixtureZone``, through the fixture frame) answers as
    the task's ``_in_assembly_zone`` of ``part_in_fixture`` -- also 1e-9 m either side of each
    bound and with the goal moved and turned."""
    from lfd_torch.sim import _kernels as _k
    from lfd_torch.sim import tasks

    env = getattr(tasks, task)(randomize_goal=True)
    rng = np.random.default_rng(5)
    for seed in range(2):
        env.reset(seed=seed)
        assert env.monitor._zone is not None
        world = env.fixture_pos + _zone_probe_points(env, rng) @ env.fixture_rot.T
        for x in world:
            p_fix = env.fixture_rot.T @ (x - env.fixture_pos)
            want = env._in_assembly_zone(p_fix)
            assert _k.in_fixture_zone(env.monitor._zone, x, env.monitor._frame) == want
            assert env._assembly_zone().contains(p_fix) == want


def test_a_subclass_with_its_own_zone_predicate_is_checked_in_python() -> None:
    """A task that overrides ``_in_assembly_zone`` below the class that declared the ``FixtureZone``
    (a new task version with other margins) is not checked with the inherited zone."""
    from lfd_torch.sim.tasks import PCBInsertionEnv

    class Wider(PCBInsertionEnv):
        def _in_assembly_zone(self, p_fix: np.ndarray) -> bool:
            return bool(np.all(np.abs(p_fix) < 1.0))

    assert PCBInsertionEnv().monitor._zone is not None
    env = Wider()
    assert env.monitor._zone is None
    env.reset(seed=0)
    assert env.monitor.unexpected_contacts() == []
