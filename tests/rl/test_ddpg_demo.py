"""DDPG from demonstrations (lfd_torch.rl.ddpg_demo): the teacher's episodes in their own buffer as
the learner sees them, kept through the FIFO's overwrite, sampled in the fixed ratio; with no
demonstrations plain DDPG record for record; checkpoints keep them; bad configs fail clearly."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import torch

from lfd_torch.eval.method import Budget
from lfd_torch.rl.checkpoint import load_checkpoint
from lfd_torch.rl.ddpg import DDPGAgent, DDPGConfig
from lfd_torch.rl.ddpg_demo import DDPGDemoAgent, DDPGDemoConfig, DDPGfD, demo_seed
from lfd_torch.rl.episodes import episode_seed
from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.sim.tasks.snap_fit import resolved_rate_action

logging.getLogger("lfd_torch.sim.tasks.base").setLevel(logging.ERROR)

_SMALL = {"hidden_sizes": (32, 32), "progress": False, "learning_starts": 16, "batch_size": 16}
_DROP = {"duration_s"}


def _same_records(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        da, db = ({k: v for k, v in r.as_dict().items() if k not in _DROP} for r in (ra, rb))
        assert json.dumps(da, sort_keys=True) == json.dumps(db, sort_keys=True)  # (NaN-aware)


def test_demonstrations_are_in_their_own_buffer_as_the_learner_sees_them():
    ag = DDPGDemoAgent({**_SMALL, "demo_episodes": 2}, seed=1)
    ag.learn(SnapFitEnv, None, Budget(episodes=1))
    m = ag.model
    db = m.demo_buffer
    st = ag.demo_stats
    assert st["episodes"] == 2 and db.size() == st["transitions"] > 0
    # replay the teacher by hand from the same start: the stored rows are its transitions
    env = SnapFitEnv()
    try:
        obs, _ = env.reset(seed=demo_seed(1, 0))
        rows, done = [], False
        while not done:
            a = np.clip(resolved_rate_action(env, 0.002), env.action_space.low, env.action_space.high)
            x = ag.transform(obs, env.fixture_pos[:2])
            obs, r, term, trunc, info = env.step(a)
            rows.append((x, a, r, term or trunc))
            done = term or trunc
    finally:
        env.close()
    for i, (x, a, r, d) in enumerate(rows):
        np.testing.assert_allclose(db.observations[i, 0], x, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(db.actions[i, 0], m.policy.scale_action(a), rtol=1e-5, atol=1e-6)
        assert db.rewards[i, 0] == pytest.approx(r, abs=1e-6) and bool(db.dones[i, 0]) == d
    assert np.all(np.abs(db.actions[: db.size()]) <= 1.0 + 1e-6)
    assert info["success"] and db.rewards[len(rows) - 1, 0] > 0  # the sparse success reward is in
    # the demonstration seeds are disjoint from the training ones
    assert demo_seed(1, 0) == episode_seed(1, 900_000) and demo_seed(1, 0) > episode_seed(1, 1200)


def test_demonstrations_survive_the_fifo_overwrite_and_fill_their_share_of_each_batch():
    cfg = {**_SMALL, "demo_episodes": 2, "buffer_size": 40, "bc_weight": 1.0}
    ref = DDPGDemoAgent(cfg, seed=0)  # the same demonstrations, the FIFO not yet full
    ref.learn(SnapFitEnv, None, Budget(env_steps=1))
    ag = DDPGDemoAgent(cfg, seed=0)
    ag.learn(SnapFitEnv, None, Budget(env_steps=100))  # more than the FIFO holds
    m = ag.model
    assert m.replay_buffer.full and m.num_timesteps > 40  # the agent's FIFO wrapped
    assert m.demo_buffer.size() == ref.model.demo_buffer.size() > 0
    for k in ("observations", "next_observations", "actions", "rewards", "dones"):
        np.testing.assert_array_equal(getattr(m.demo_buffer, k), getattr(ref.model.demo_buffer, k))
    assert m.n_demo_rows == 4  # 0.25 of 16
    # every update had demonstration rows (the Q-filter ran on them)
    assert len(m.q_filter_pass) == m._n_updates > 0
    assert all(0.0 <= p <= 1.0 for p in m.q_filter_pass)


def test_with_no_demonstrations_the_agent_repeats_plain_ddpg():
    cfg = {**_SMALL, "switch_max_episodes": 2}
    plain = DDPGAgent(cfg, seed=2)
    rec_plain = plain.learn(SnapFitEnv, None, Budget(episodes=4))
    demo = DDPGDemoAgent({**cfg, "demo_episodes": 0, "bc_weight": 1.0}, seed=2, name="ddpg")
    rec_demo = demo.learn(SnapFitEnv, None, Budget(episodes=4))
    assert isinstance(demo.model, DDPGfD) and demo.model.demo_buffer is None and plain.model._n_updates > 0
    _same_records(rec_plain, rec_demo)
    for k, v in plain.model.policy.state_dict().items():
        assert torch.equal(v, demo.model.policy.state_dict()[k]), k


def test_checkpoint_keeps_the_demonstrations_and_resume_repeats_the_uninterrupted_run(tmp_path):
    cfg = {**_SMALL, "switch_max_episodes": 2, "demo_episodes": 2, "bc_weight": 1.0}
    full = DDPGDemoAgent({**cfg, "checkpoint_dir": str(tmp_path / "a")}, seed=3)
    rec_full = full.learn(SnapFitEnv, None, Budget(episodes=4))
    part = DDPGDemoAgent({**cfg, "checkpoint_dir": str(tmp_path / "b")}, seed=3)
    part.learn(SnapFitEnv, None, Budget(episodes=3))
    state = load_checkpoint(tmp_path / "b" / "last.pt")  # weights_only=True inside
    n = part.model.demo_buffer.size()
    assert state["agent"]["demonstrations"]["pos"] == n > 0
    resumed = DDPGDemoAgent({**cfg, "checkpoint_dir": str(tmp_path / "b")}, seed=3)
    rec_res = resumed.learn(SnapFitEnv, None, Budget(episodes=4))
    assert resumed.resumed_from == 3 and resumed.demo_stats == part.demo_stats
    assert resumed.demo_stats["transitions"] == n  # restored, not recorded again
    for k in ("observations", "actions", "rewards", "dones"):
        np.testing.assert_array_equal(
            getattr(resumed.model.demo_buffer, k), getattr(full.model.demo_buffer, k)
        )
    _same_records(rec_full, rec_res)
    for k, v in full.model.policy.state_dict().items():
        assert torch.equal(v, resumed.model.policy.state_dict()[k]), k


def test_the_bc_term_pulls_the_actor_toward_the_demonstrated_actions():
    ag = DDPGDemoAgent(
        {**_SMALL, "demo_episodes": 2, "bc_weight": 100.0, "q_filter": False, "actor_learning_rate": 1e-3},
        seed=0,
    )
    ag.learn(SnapFitEnv, None, Budget(env_steps=20))
    m = ag.model
    n = m.demo_buffer.size()
    x = torch.as_tensor(m.demo_buffer.observations[:n, 0], dtype=torch.float32)
    a = torch.as_tensor(m.demo_buffer.actions[:n, 0])

    def bc() -> float:
        with torch.no_grad():
            return float(((m.actor(x) - a) ** 2).sum(1).mean())

    before = bc()
    m.train(gradient_steps=200, batch_size=m.batch_size)
    assert bc() < 0.5 * before


def test_pretraining_updates_on_demonstrations_before_the_first_env_step():
    cfg = {**_SMALL, "demo_episodes": 2, "bc_weight": 1.0, "demo_pretrain_steps": 30, "learning_starts": 1000}
    ag = DDPGDemoAgent(cfg, seed=0)
    ag.learn(SnapFitEnv, None, Budget(episodes=1))  # one episode, before learning_starts: no update
    m = ag.model
    assert m._n_updates == 30 and ag.demo_stats["pretrain_steps"] == 30
    assert len(m.q_filter_pass) == 30 and 0 < m.num_timesteps < 1000


def test_bad_config_errors():
    with pytest.raises(ValueError, match="demo_episodes"):
        DDPGDemoConfig(demo_episodes=-1)
    with pytest.raises(ValueError, match="demo_batch_fraction"):
        DDPGDemoConfig(demo_batch_fraction=1.0)
    with pytest.raises(ValueError, match="demonstration rows"):
        DDPGDemoConfig(demo_episodes=10, batch_size=2, demo_batch_fraction=0.1)
    with pytest.raises(ValueError, match="bc_weight"):
        DDPGDemoConfig(bc_weight=float("nan"))
    with pytest.raises(ValueError, match="demo_pretrain_steps"):
        DDPGDemoConfig(demo_pretrain_steps=10)  # no demonstrations to pre-train on
    with pytest.raises(ValueError, match="demo_down"):
        DDPGDemoConfig(demo_down=0.0)
    with pytest.raises(TypeError, match="unknown DDPGDemoConfig option"):
        DDPGDemoConfig.from_mapping({"demos": 10})
    # the paper's settings are the defaults; demonstrations are off unless asked for
    paper = DDPGConfig()
    c = DDPGDemoConfig()
    assert c.demo_episodes == 0 and all(getattr(c, k) == getattr(paper, k) for k in paper.hyper_parameters())
