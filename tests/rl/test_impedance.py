"""Seed 003's pure impedance baseline: a constant desired force on the peg-in-hole."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.method import Method
from lfd_torch.eval.rollout import run_episode
from lfd_torch.rl.impedance import ImpedanceBaseline, ImpedanceConfig
from lfd_torch.sim.tasks import PegInHoleEnv


def _episode(method, env, angle_deg, seed=0):
    """One episode through the experiments' run_episode."""
    spec = EpisodeSpec("angle", 0, seed, {"initial_error": {"angle_deg": angle_deg, "axis_deg": 30.0}})
    return run_episode(env, method, spec, seed=0, settle_time=0.0)


def test_fixed_force_inserts_aligned_and_jams_beyond_the_threshold():
    logging.disable(logging.WARNING)
    m = ImpedanceBaseline()
    assert isinstance(m, Method) and m.learn(lambda: None, None, None) == []
    assert m.env_requirements().action_mode == "force"
    env = PegInHoleEnv()
    ok = _episode(m, env, 0.0)
    assert ok.record.success and ok.record.failure_reason == "none"
    # the episode's traces for Fig. 10: one point per step plus the reset's
    assert ok.data["wrench"].shape == (ok.record.n_steps + 1, 6) and ok.data["depth"][-1] >= env.goal_depth
    tr = _episode(m, env, 6.0)  # beyond the measured 3-3.5 deg jam threshold (0.1 mm clearance)
    assert not tr.record.success and tr.record.failure_reason == "timeout"
    assert 0.0 < tr.record.extras["insertion_depth"] < env.goal_depth
    env.close()
    logging.disable(logging.NOTSET)


def test_action_is_the_configured_constant_and_checked_against_the_env():
    m = ImpedanceBaseline({"desired_wrench": [1.0, 0.0, 22.0, 0.0, 0.1]})
    a = m.act(None)
    np.testing.assert_array_equal(a, [1.0, 0.0, 22.0, 0.0, 0.1])
    a[0] = 99.0
    assert m.act(None)[0] == 1.0  # callers cannot change the method's action
    env = PegInHoleEnv()
    with pytest.raises(ValueError, match="outside the env's action space"):
        _episode(ImpedanceBaseline({"desired_wrench": [0, 0, 40.0, 0, 0]}), env, 0.0)
    with pytest.raises(ValueError, match="5 finite numbers"):
        ImpedanceConfig(desired_wrench=(0.0, 25.0))
    env.close()
