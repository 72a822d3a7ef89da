"""lfd_torch/InsertRotate-v0 (seed 001's insert-and-rotate task) with real MuJoCo physics."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import lfd_torch.sim  # noqa: F401 - registers the ids
from lfd_torch.sim.insert_rotate_teacher import (
    NOMINAL_STYLE,
    CartesianPath,
    InsertRotateTeacher,
    make_teacher_env,
    nominal_reference,
)
from lfd_torch.sim.tasks.insert_rotate import DEFAULT_CONTACT_RULES, PHASES, ContactRule, InsertRotateEnv


@pytest.fixture(scope="module")
def env() -> InsertRotateEnv:
    e = make_teacher_env(terminate_on_success=True)
    yield e
    e.close()


@pytest.fixture(scope="module")
def nominal(env: InsertRotateEnv) -> dict[str, np.ndarray]:
    return nominal_reference(env)


def _play(env: InsertRotateEnv, q_ref: np.ndarray) -> tuple[list[dict], int]:
    env.reset(seed=0, options={"initial_joints": q_ref[0]})
    infos = []
    for k, a in enumerate(q_ref):
        _, _, term, trunc, info = env.step(a)
        infos.append(info)
        if term or trunc:
            return infos, k
    return infos, len(q_ref) - 1


def test_gym_id_builds_the_env_with_joint_actions_and_collision_abort() -> None:
    e = gym.make("lfd_torch/InsertRotate-v0").unwrapped
    assert isinstance(e, InsertRotateEnv)
    assert e.cfg.action_mode == "joint" and e.cfg.abort_on_collision is True
    assert e.action_space.shape == (7,)
    assert e.bayonet.clearance == pytest.approx(0.002)
    e.close()


def test_the_tight_id_is_the_same_task_with_the_production_clearance() -> None:
    # issue 13: lfd_torch/InsertRotateTight-v0 = InsertRotate-v0 with 0.5 mm per direction; the
    # prototype id keeps its 2 mm, and every other size is the same
    tight = gym.make("lfd_torch/InsertRotateTight-v0").unwrapped
    proto = gym.make("lfd_torch/InsertRotate-v0").unwrapped
    assert tight.bayonet.clearance == pytest.approx(0.0005)
    assert proto.bayonet.clearance == pytest.approx(0.002)
    assert dataclasses.replace(tight.bayonet, clearance=0.002) == proto.bayonet
    assert tight.cfg == proto.cfg
    tight.close()
    proto.close()


def test_nominal_scripted_motion_succeeds_without_unexpected_contact(env, nominal) -> None:
    infos, k = _play(env, nominal["joints"])
    last = infos[-1]
    assert last["success"], last["failure_reason"]
    assert last["failure_reason"] == "none" and not last["collided"]
    assert abs(last["lug_angle_deg"]) <= 3.0
    # the motion passes through the three phases in order
    seen = [PHASES.index(i["phase"]) for i in infos]
    assert seen[0] == 0 and seen[-1] == 2
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False))


def test_motion_through_the_slot_wall_aborts_at_the_first_collision(env, nominal) -> None:
    # the nominal motion shifted 6 mm sideways (3x the clearance) before the insertion: it runs into
    # the receptacle's top beside the slot
    tip = nominal["tip"].copy()
    i_ins = int(np.argmax(nominal["phase"] >= 1))
    w = np.clip(np.arange(len(tip)) / i_ins, 0.0, 1.0)
    tip[:, 1] += 0.006 * w
    teacher = InsertRotateTeacher(env, NOMINAL_STYLE)
    q = teacher.joint_path(
        CartesianPath(nominal["t"], tip, nominal["yaw"], nominal["phase"]), nominal["joints"][0]
    )
    infos, k = _play(env, q)
    last = infos[-1]
    assert last["failure_reason"] == "unexpected_collision"
    assert not last["success"]
    assert k < len(q) - 1  # aborted before the motion ended
    fc = last["first_collision"]
    assert fc is not None and last["collision_step"] == fc["policy_step"] == k
    assert fc["geom1"].startswith("part_") or fc["geom2"].startswith("part_")
    assert fc["phase"] == "insertion"
    assert fc["reason"] in ("force_above_limit", "pair_not_allowed")
    assert (
        fc["normal_force"] > DEFAULT_CONTACT_RULES["insertion"].max_force
        or fc["reason"] == "pair_not_allowed"
    )
    # the part stands on top of the receptacle, 6 mm beside the slot axis
    p = env.part_in_fixture()
    assert p[2] > env.bayonet.z_top - env.bayonet.chamfer
    assert abs(p[1] - 0.006) < 0.002


def test_phases_are_classified_by_where_the_part_is(env) -> None:
    b = env.bayonet
    c = b.clearance
    assert env.contact_phase(np.array([0.0, 0.0, b.z_top + 0.02])) == "approach"
    assert env.contact_phase(np.array([0.0, 0.02, 0.01])) == "approach"  # beside the receptacle's axis
    assert env.contact_phase(np.array([0.0, 0.0, b.z_top - 0.005])) == "insertion"
    assert env.contact_phase(np.array([0.001, 0.0, c + 0.002])) == "insertion"
    assert env.contact_phase(np.array([0.0, 0.0, 0.0])) == "rotation"
    assert env.contact_phase(np.array([0.0, 0.0, c])) == "rotation"
    # the rules: nothing in the approach, no lead-in during the rotation
    assert not DEFAULT_CONTACT_RULES["approach"].groups
    assert "lead_in" in DEFAULT_CONTACT_RULES["insertion"].groups
    assert "lead_in" not in DEFAULT_CONTACT_RULES["rotation"].groups


def test_a_contact_the_phase_does_not_allow_is_unexpected(nominal) -> None:
    # with rule tables allowing no receptacle contact in the insertion and rotation, the first contact of
    # the nominal motion is an unexpected collision of kind "pair_not_allowed"
    rules = {
        **DEFAULT_CONTACT_RULES,
        "insertion": ContactRule(frozenset(), 10.0),
        "rotation": ContactRule(frozenset(), 15.0),
    }
    e = make_teacher_env(terminate_on_success=True)
    strict = InsertRotateEnv(config=e.cfg, contact_rules=rules)
    e.close()
    tip = nominal["tip"].copy()
    tip[:, 2] -= 0.0025  # the bottom 0.5 mm into the floor: the nominal motion must touch it
    teacher = InsertRotateTeacher(strict, NOMINAL_STYLE)
    strict.reset(seed=0)
    q = teacher.joint_path(
        CartesianPath(nominal["t"], tip, nominal["yaw"], nominal["phase"]), nominal["joints"][0]
    )
    infos, _ = _play(strict, q)
    fc = infos[-1]["first_collision"]
    assert infos[-1]["failure_reason"] == "unexpected_collision"
    assert fc["reason"] == "pair_not_allowed" and fc["phase"] in ("insertion", "rotation")
    strict.close()


def test_joint_targets_are_rate_limited(env) -> None:
    env.reset(seed=1)
    q0 = env.driver.joint_positions()
    target = q0.copy()
    target[0] += 0.5
    env.step(target)
    dq = env.commanded_joints() - q0
    assert dq[0] == pytest.approx(env.max_joint_speed * env.dt)
    assert np.allclose(dq[1:], 0.0)


def test_leaving_the_safety_envelope_ends_the_episode() -> None:
    e = InsertRotateEnv(envelope=(0.12, 0.12, 0.30))
    e.reset(seed=2)
    q = e.driver.joint_positions()
    q[0] += 0.8  # swings the part sideways by ~0.4 m
    info = {}
    for _ in range(80):
        _, _, term, trunc, info = e.step(q)
        if term or trunc:
            break
    assert info["failure_reason"] == "left_workspace"
    e.close()


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"initial_joints": [0.0] * 6}, "initial_joints"),
        ({"initial_joints": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan]}, "initial_joints"),
        ({"initial_joints": [0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0]}, "joint limits"),
        ({"initial_pos": (0, 0, 0)}, "unknown option"),
    ],
)
def test_bad_reset_options_name_the_problem(env, options, match) -> None:
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_bad_constructor_arguments_name_the_problem() -> None:
    with pytest.raises(ValueError, match="contact_rules"):
        InsertRotateEnv(contact_rules={"approach": ContactRule(frozenset(), 0.0)})
    with pytest.raises(ValueError, match="unknown groups"):
        InsertRotateEnv(
            contact_rules={**DEFAULT_CONTACT_RULES, "approach": ContactRule(frozenset({"lid"}), 1.0)}
        )
    with pytest.raises(ValueError, match="clearance"):
        InsertRotateEnv(clearance=-0.001)
    with pytest.raises(ValueError, match="max_joint_speed"):
        InsertRotateEnv(max_joint_speed=0.0)


def test_env_checker_passes() -> None:
    from gymnasium.utils.env_checker import check_env

    e = gym.make("lfd_torch/InsertRotate-v0")
    check_env(e.unwrapped, skip_render_check=True)
    e.close()
