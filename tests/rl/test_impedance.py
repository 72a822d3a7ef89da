"""Seed 003's pure impedance baseline: a constant desired force on the peg-in-hole."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pytest

from lfd_torch.rl.impedance import ImpedanceBaseline, ImpedanceConfig
from lfd_torch.sim.tasks import PegInHoleEnv


def _episode(method, env, angle_deg, seed=0):
    """A plain loop over env.step (the experiment runner's run_episode does this in the experiments)."""
    obs, info = env.reset(seed=seed, options={"initial_error": {"angle_deg": angle_deg, "axis_deg": 30.0}})
    method.reset(SimpleNamespace(env=env))
    while True:
        obs, r, term, trunc, info = env.step(method.act(obs))
        if term or trunc:
            return info


def test_fixed_force_inserts_aligned_and_jams_beyond_the_threshold():
    logging.disable(logging.WARNING)
    m = ImpedanceBaseline()
    assert m.learn(lambda: None) == [] and m.env_requirements().action_mode == "force"
    env = PegInHoleEnv()
    assert _episode(m, env, 0.0)["success"]
    info = _episode(m, env, 6.0)  # beyond the measured 3-3.5 deg jam threshold (0.1 mm clearance)
    assert not info["success"] and info["failure_reason"] == "timeout"
    assert 0.0 < info["insertion_depth"] < env.goal_depth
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
        ImpedanceBaseline({"desired_wrench": [0, 0, 40.0, 0, 0]}).reset(SimpleNamespace(env=env))
    with pytest.raises(ValueError, match="5 finite numbers"):
        ImpedanceConfig(desired_wrench=(0.0, 25.0))
    env.close()
