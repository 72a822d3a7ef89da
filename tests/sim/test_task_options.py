"""Task env options: configs are values, partial configs keep the task's defaults, reset options
are validated by name, and a failed reset leaves the env unusable until a reset succeeds."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from lfd_torch.sim.tasks import PCBInsertionEnv, PegInHoleEnv, SnapFitEnv, TaskConfig

ENVS = [PCBInsertionEnv, PegInHoleEnv, SnapFitEnv]


# ---------------------------------------------------------------------------------- item 6: configs
def test_keyword_overrides_do_not_mutate_callers_config():
    cfg = TaskConfig(max_episode_time=12.0)
    before = copy.deepcopy(cfg)
    env = PegInHoleEnv(config=cfg, policy_rate=5.0)
    assert cfg == before
    assert env.cfg.policy_rate == 5.0 and env.cfg.max_episode_time == 12.0
    other = PegInHoleEnv(config=cfg)  # the same config object, reused, gives the config's values
    assert other.cfg.policy_rate == 2.0 and other.cfg.max_episode_time == 12.0


def test_env_config_is_a_value():
    env = PegInHoleEnv()
    with pytest.raises(AttributeError):
        env.cfg.policy_rate = 100.0  # type: ignore[misc]


def test_partial_config_keeps_the_tasks_defaults():
    peg = PegInHoleEnv(config=TaskConfig(policy_rate=5.0))
    assert peg.cfg.action_mode == "force" and peg.cfg.observation_mode == "hole_state"
    assert peg.cfg.max_episode_time == 30.0 and peg.cfg.policy_rate == 5.0
    pcb = PCBInsertionEnv(config=TaskConfig(abort_on_collision=True))
    assert pcb.cfg.policy_rate == 50.0 and pcb.cfg.force_limit == 60.0 and pcb.cfg.abort_on_collision
    snap = SnapFitEnv(force_band=(0.0, 80.0), config=TaskConfig(randomize_goal=True))
    assert snap.cfg.action_mode == "joint_delta" and snap.cfg.observation_mode == "multimodal26"
    assert snap.cfg.force_limit == 80.0 and snap.cfg.randomize_goal
    # fields a task does not set take the common default
    assert peg.cfg.robot == "panda" and peg.cfg.controller_rate == 1000.0


@pytest.mark.parametrize("env_cls", ENVS)
def test_no_config_equals_empty_config(env_cls):
    assert env_cls().cfg == env_cls(config=TaskConfig()).cfg


def test_unknown_config_option_is_named():
    with pytest.raises(TypeError, match="policy_rat"):
        PegInHoleEnv(policy_rat=5.0)


# --------------------------------------------------------------------------- item 7: reset options
def _pose_action(env):
    p, q = env.driver.ee_pose()
    return np.concatenate([p, q, np.zeros(6), [0.0]])


def test_step_after_a_failed_reset_raises_until_a_reset_succeeds():
    env = PCBInsertionEnv()
    env.reset(seed=0)
    env.step(_pose_action(env))
    p, q = env.driver.ee_pose()
    with pytest.raises(ValueError):
        env.reset(seed=1, options={"initial_pose": (p, np.zeros(4))})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_pose_action(env))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_pose_action(env))  # still, until a reset succeeds
    env.reset(seed=1)
    env.step(_pose_action(env))


def test_step_before_the_first_reset_raises():
    env = PCBInsertionEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(env.action_space.shape))


@pytest.mark.parametrize("env_cls", ENVS)
def test_unknown_reset_option_is_named(env_cls):
    env = env_cls()
    with pytest.raises(ValueError, match="initial_pos'"):
        env.reset(seed=0, options={"initial_pos": (np.zeros(3), np.array([1.0, 0, 0, 0]))})


def test_clearance_is_not_a_reset_option():
    env = PegInHoleEnv()
    with pytest.raises(ValueError, match="clearance"):
        env.reset(seed=0, options={"clearance": 1e-4})


def test_unknown_initial_error_key_is_named():
    env = PegInHoleEnv()
    with pytest.raises(ValueError, match="angle'"):
        env.reset(seed=0, options={"initial_error": {"angle": 2.0}})


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: PegInHoleEnv(clearance=-1e-4), "clearance"),
        (lambda: PCBInsertionEnv(clearance=-1e-4), "clearance"),
        (lambda: PegInHoleEnv(clearance=math.nan), "clearance"),
    ],
)
def test_negative_clearance_is_rejected_by_name(make, name):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.parametrize(
    ("quat", "pos"),
    [
        (np.zeros(4), np.array([0.4, 0.0, 0.3])),
        (np.array([math.nan, 1.0, 0.0, 0.0]), np.array([0.4, 0.0, 0.3])),
        (np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.4, math.nan, 0.3])),
        (np.array([0.0, 1.0, 0.0]), np.array([0.4, 0.0, 0.3])),
    ],
    ids=["zero_quat", "nan_quat", "nan_pos", "short_quat"],
)
@pytest.mark.parametrize("env_cls", ENVS)
def test_bad_initial_pose_names_the_option(env_cls, quat, pos):
    env = env_cls()
    with pytest.raises(ValueError, match="initial_pose"):
        env.reset(seed=0, options={"initial_pose": (pos, quat)})


@pytest.mark.parametrize(
    "goal",
    [
        (np.array([0.5, math.nan, 0.0]), 0.0),
        (np.array([0.5, 0.0, 0.0]), math.inf),
        (np.array([0.5, 0.0]), 0.0),
        (np.array([0.5, 0.0, 0.0]),),
    ],
    ids=["nan_pos", "inf_yaw", "short_pos", "no_yaw"],
)
def test_bad_goal_names_the_option_and_leaves_the_model_alone(goal):
    env = PCBInsertionEnv()
    env.reset(seed=0)
    fixture_pos = env.model.body_pos.copy()
    with pytest.raises(ValueError, match="goal"):
        env.reset(seed=0, options={"goal": goal})
    np.testing.assert_array_equal(env.model.body_pos, fixture_pos)


def test_valid_options_still_work():
    env = PegInHoleEnv()
    env.reset(seed=0, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": 1.0, "axis_deg": 0.0}})
    assert env.initial_error["angle_deg"] == 1.0
    snap = SnapFitEnv()
    snap.reset(seed=0, options={"initial_offset": (0.001, 0.0, 1.0)})
    assert snap.initial_offset == (0.001, 0.0, 1.0)
    pcb = PCBInsertionEnv()
    pcb.reset(seed=0)
    p, q = pcb.pre_assembly_pose()
    pcb.reset(seed=0, options={"goal": (pcb.fixture_pos.copy(), 0.1), "initial_pose": (p, 2.0 * q)})
    np.testing.assert_allclose(np.linalg.norm(pcb.initial_pose[1]), 1.0)
