"""Peg-in-hole (seed 003): the safety envelope, the MDP depth and reward bounds, success in the bore.

The recorded episodes (``tests/sim/data/peg_sac_exploration_blowups.json``) are training episodes of
stable-baselines3's SAC with its default settings on the env before the envelope existed; replayed open
loop on the control code of that time they reproduced the recorded outcomes exactly (686.9 N with
``panda_link7`` on the table and the peg tip 257 mm above the bore; 148.4 N; a "success" 71 mm beside the
hole). The faster control code of issue 12 gives the same torques to 1e-10 N m per physics step, but over
these 25 s episodes of unbounded drift the rounding differences grow (episode 23 no longer reaches the
table without the envelope), so the tests below do not depend on the exact replay of a blow-up: with the
envelope the episodes end within a few steps, and the reward bound without it is tested on a blow-up
that follows from the control law itself (eq. 2 with K_p = 0: a desired lateral force without contact
makes the commanded pose drift until the arm hits something).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from lfd_torch.sim.tasks import PegInHoleEnv

_DATA = json.loads((Path(__file__).parent / "data" / "peg_sac_exploration_blowups.json").read_text())
_EPISODES = {e["seed"]: e for e in _DATA["episodes"]}


def _replay(env, seed, actions):
    env.reset(seed=seed)
    rewards, infos, obs = [], [], []
    for a in actions:
        o, r, term, trunc, info = env.step(np.asarray(a))
        rewards.append(r)
        infos.append(info)
        obs.append(o)
        if term or trunc:
            break
    return np.array(rewards), infos, np.array(obs)


@pytest.mark.parametrize("seed", [23, 7])
def test_recorded_sac_blowups_end_as_left_workspace_below_the_force_limit(seed, caplog):
    ep = _EPISODES[seed]
    env = PegInHoleEnv()
    with caplog.at_level(logging.ERROR):
        rewards, infos, _ = _replay(env, seed, ep["actions"])
    info = infos[-1]
    assert info["failure_reason"] == "left_workspace", (info["failure_reason"], info["max_force"])
    assert info["max_force"] < env.cfg.force_limit and info["max_moment"] < env.cfg.torque_limit
    assert not info["collided"]  # no link reaches the table
    assert len(rewards) < ep["n_steps"]
    # the commanded pose stayed inside the envelope: frozen at its last admissible value
    assert env.workspace_violation(*env.driver.admittance.commanded_pose) is None
    # r_end = -1 (eq. 9) on the last step: r = -1/N_max + delta p_z / H - 1 with |delta p_z / H| <= 1
    assert rewards[-1] <= -1.0 / env.n_max + 1.0 - 1.0
    env.close()


def test_success_requires_the_tip_inside_the_bore():
    """A peg lowered to the goal depth beside the block is not inserted (pose mode: no envelope)."""
    env = PegInHoleEnv(action_mode="pose", policy_rate=2.0)
    env.reset(seed=0, options={"initial_error": {"angle_deg": 0.0}})
    q = env.goal_quat
    infos = []
    for tip in ((0.0, 0.0, 0.02), (0.045, 0.0, 0.02), (0.045, 0.0, -0.032), (0.045, 0.0, -0.032)):
        p, _ = env.fixture_to_ee_pose(np.array(tip))
        a = np.concatenate([p, q, np.zeros(6), [0.0]])
        _, _, term, trunc, info = env.step(a)
        infos.append(info)
        if term or trunc:
            break
    assert env.part_in_fixture()[2] < -env.goal_depth  # deep enough, but 45 mm off the axis
    assert not any(i["success"] for i in infos)
    env.close()


def test_reward_of_a_blowup_stays_in_seed003_range_without_the_envelope():
    """The bound comes from the depth definition alone: with the envelope switched off, a constant
    desired lateral force (no contact to balance it) drives the commanded pose away until the force
    limit ends the episode; every reward stays in [-1/N_max - 2, -1/N_max + 2]."""
    env = PegInHoleEnv(workspace=None)
    env.reset(seed=0)
    rewards, obs = [], []
    for _ in range(env.n_max):
        o, r, term, trunc, info = env.step(np.array([5.0, 0.0, 20.0, 0.0, 0.0]))
        rewards.append(r)
        obs.append(o)
        if term or trunc:
            break
    assert info["failure_reason"] == "excessive_force" and info["max_force"] > env.cfg.force_limit
    lo, hi = -1.0 / env.n_max - 2.0, -1.0 / env.n_max + 2.0
    assert min(rewards) >= lo and max(rewards) <= hi
    assert np.all(np.abs(np.array(obs)[:, 6]) <= env.goal_depth + 1e-15)
    # the recorded SAC episodes replayed without the envelope stay in the range as well, however they end
    for seed, ep in _EPISODES.items():
        rew, _, o = _replay(env, seed, ep["actions"])
        assert rew.min() >= lo and rew.max() <= hi, seed
        assert np.all(np.abs(o[:, 6]) <= env.goal_depth + 1e-15), seed
    env.close()


def test_reward_stays_in_seed003_range_under_random_actions():
    env = PegInHoleEnv()
    rng = np.random.default_rng(5)
    lo, hi = -1.0 / env.n_max - 2.0, -1.0 / env.n_max + 2.0
    n = 0
    for ep in range(4):
        obs, _ = env.reset(seed=100 + ep)
        for _ in range(15):  # bounded steps
            a = rng.uniform(env.action_space.low, env.action_space.high)
            obs, r, term, trunc, info = env.step(a)
            n += 1
            assert lo <= r <= hi
            assert 0.0 <= obs[5] <= env.goal_depth and abs(obs[6]) <= env.goal_depth
            if term or trunc:
                break
    assert n > 10
    env.close()


def test_reward_follows_eq8_with_h_the_goal_depth():
    env = PegInHoleEnv()
    obs, info0 = env.reset(seed=0, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": 0.0}})
    assert obs[5] == 0.0  # the tip starts above the bore
    rewards = []
    while True:
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.0, 25.0, 0.0, 0.0]))
        rewards.append(r)
        if term or trunc:
            break
    assert info["success"] and term
    # p_z goes 0 -> H: sum of delta p_z / H is 1, plus r_end = +1
    assert sum(rewards) == pytest.approx(-len(rewards) / env.n_max + 1.0 + 1.0, abs=1e-12)
    assert obs[5] == env.goal_depth and info["insertion_depth"] >= env.goal_depth
    env.close()


def test_workspace_violation_names_each_bound():
    env = PegInHoleEnv()
    env.reset(seed=0, options={"initial_error": {"angle_deg": 0.0}})
    ws = env.workspace
    q0 = env.goal_quat

    def pose(tip, q_rel=None):
        return env.fixture_to_ee_pose(np.array(tip), q_rel)

    assert env.workspace_violation(*pose((0.0, 0.0, 0.0))) is None
    assert "off the hole axis" in env.workspace_violation(*pose((ws.lateral * 1.01, 0.0, 0.0)))
    assert "above the bore top" in env.workspace_violation(*pose((0.0, 0.0, ws.height * 1.01)))
    below = -(env.peg.depth + ws.below_floor * 1.01)
    assert "under the hole floor" in env.workspace_violation(*pose((0.0, 0.0, below)))
    from lfd_torch.sim.tasks.base import quat_from_axis_angle

    tilt = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(ws.tilt_deg + 0.1))
    assert "tilt" in env.workspace_violation(*pose((0.0, 0.0, 0.0), tilt))
    ok = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(ws.tilt_deg - 0.1))
    assert env.workspace_violation(*pose((0.0, 0.0, 0.0), ok)) is None
    assert q0.shape == (4,)
    env.close()


def test_envelope_coordinates_of_known_poses():
    env = PegInHoleEnv()
    env.reset(
        seed=0, options={"initial_error": {"lateral": (3e-4, -4e-4), "angle_deg": 3.0, "axis_deg": 30.0}}
    )
    from lfd_torch.sim.tasks.base import quat_from_axis_angle

    tilt = quat_from_axis_angle(np.array([np.cos(0.4), np.sin(0.4), 0.0]), np.radians(7.0))
    lat, ang, h = env.envelope_coordinates(*env.fixture_to_ee_pose(np.array([0.003, 0.004, -0.012]), tilt))
    assert lat == pytest.approx(0.005, abs=1e-9)
    assert ang == pytest.approx(7.0, abs=1e-6)
    assert h == pytest.approx(-0.012, abs=1e-9)
    # the start: the reset's initial error, tip chamfer + start height above the bore top
    lat0, ang0, h0 = env.envelope_coordinates(*env.initial_pose)
    assert lat0 == pytest.approx(5e-4, abs=1e-9)
    assert ang0 == pytest.approx(3.0, abs=1e-6)
    assert h0 == pytest.approx(env.peg.chamfer + env.start_height, abs=1e-9)
    env.close()


def test_start_outside_the_envelope_is_refused():
    env = PegInHoleEnv()
    with pytest.raises(ValueError, match="safety envelope"):
        env.reset(seed=0, options={"initial_error": {"angle_deg": 11.0}})
    env2 = PegInHoleEnv(workspace={"tilt_deg": 15.0})
    env2.reset(seed=0, options={"initial_error": {"angle_deg": 11.0}})  # a wider envelope admits it
    with pytest.raises(ValueError, match="positive"):
        PegInHoleEnv(workspace={"lateral": -1.0})


def test_action_space_is_seed003_table():
    env = PegInHoleEnv()
    np.testing.assert_array_equal(env.action_space.low, [-5, -5, 20, -0.5, -0.5])
    np.testing.assert_array_equal(env.action_space.high, [5, 5, 30, 0.5, 0.5])
    assert env.n_max == 60 and env.cfg.force_limit == 70.0 and env.cfg.torque_limit == 4.0
