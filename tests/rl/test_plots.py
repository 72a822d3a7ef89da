"""RL plots: learning-curve statistics over seeds and the three figures (real records of a short run)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from lfd_torch.eval.compare import learning_curves
from lfd_torch.eval.method import Budget
from lfd_torch.eval.plots import plot_learning_curves
from lfd_torch.rl.episodes import training_record
from lfd_torch.rl.plots import moving_average, plot_critic_losses, plot_episode_traces
from lfd_torch.rl.sac import SACAgent
from lfd_torch.sim.tasks import PegInHoleEnv


def _rec(ep, ret, ok, stage="train"):
    summary = {
        "episode": ep,
        "success": ok,
        "failure_reason": "none" if ok else "timeout",
        "return": ret,
        "n_steps": 5,
        "executed_path_length": 0.0,
        "duration_s": 1.0,
        "peak_force": 1.0,
        "peak_moment": 0.1,
        "final_depth": 0.01,
    }
    r = training_record(summary, method="sac", seed=0).as_dict()
    r["stage"] = stage
    return r


def test_moving_average_is_a_trailing_mean():
    np.testing.assert_allclose(moving_average(np.array([1.0, 0.0, 1.0, 1.0]), 2), [1.0, 0.5, 0.5, 1.0])
    with pytest.raises(ValueError):
        moving_average(np.ones(3), 0)


def test_learning_curves_per_seed_from_the_ordered_training_records():
    runs = [_rec(0, 1.0, True), _rec(1, 3.0, True), _rec(0, 9.0, True, stage="eval")]
    other = [_rec(0, -1.0, False), _rec(1, 1.0, True), _rec(2, 2.0, True)]
    for r in other:
        r["seed"] = 1
    x, curves = learning_curves(runs + other, "return", window=2)["sac"]
    assert x == [1, 2, 3]
    np.testing.assert_allclose(curves[0], [1.0, 2.0, np.nan])  # the eval record is not a training episode
    np.testing.assert_allclose(curves[1], [-1.0, 0.0, 1.5])
    _, success = learning_curves(runs + other, "success", window=2)["sac"]
    np.testing.assert_allclose(success[1], [0.0, 0.5, 1.0])


def test_figures_from_a_short_training_run(tmp_path):
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    agent = SACAgent({"gradient_steps": 3, "learning_starts": 5, "batch_size": 8, "progress": False}, seed=0)
    records = agent.learn(lambda: PegInHoleEnv(max_episode_time=2.0), None, Budget(episodes=3))
    logging.disable(logging.NOTSET)
    dicts = [r.as_dict() for r in records]
    second = [dict(r, seed=1) for r in dicts[:2]]
    p6 = plot_learning_curves(dicts + second, tmp_path / "fig6.png", window=2)
    p7 = plot_critic_losses({"sac seed 0": agent.model.update_history}, tmp_path / "fig7.png", smooth=2)
    trace = agent.last_trace
    assert trace["wrench"].shape == (records[-1].n_steps + 1, 6) and trace["action"].shape[1] == 5
    p10 = plot_episode_traces(trace, tmp_path / "fig10.png")
    for p in (p6, p7, p10):
        assert p.exists() and p.stat().st_size > 10_000
    with pytest.raises(ValueError, match="wrench"):
        plot_episode_traces({"wrench": np.zeros((3, 2)), "depth": np.zeros(3)}, tmp_path / "x.png")
