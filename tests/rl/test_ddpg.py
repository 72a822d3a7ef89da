"""Seed 002's DDPG (lfd_torch.rl.ddpg): SB3 parity with the new parts off, separate learning rates,
adaptive parameter-space noise (Plappert et al. 2018), the OU -> parameter-noise switch, the
unperturbed actor in evaluation, the state transform and checkpoints with resume."""

from __future__ import annotations

import json
import logging

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3
import torch
import torch.nn as nn
from stable_baselines3.common.monitor import Monitor

from lfd_torch.eval.method import Budget
from lfd_torch.rl.checkpoint import load_checkpoint
from lfd_torch.rl.ddpg import (
    DDPG,
    DDPGAgent,
    DDPGConfig,
    ExplorationSwitch,
    LayerNormTD3Policy,
    ParameterNoise,
    StateTransform,
)
from lfd_torch.sim.tasks import SnapFitEnv

logging.getLogger("lfd_torch.sim.tasks.base").setLevel(logging.ERROR)

_SMALL = {"hidden_sizes": (32, 32), "progress": False, "learning_starts": 16, "batch_size": 16}


def test_config_defaults_are_seed002_and_reach_sb3():
    c = DDPGConfig()
    assert (c.critic_learning_rate, c.actor_learning_rate, c.gamma, c.tau) == (1e-4, 1e-5, 0.9, 0.001)
    assert (c.buffer_size, c.batch_size, c.hidden_sizes) == (20_000, 64, (300, 200))
    kw = c.sb3_kwargs(7)
    assert kw["policy_kwargs"]["net_arch"] == [300, 200] and kw["policy_kwargs"]["activation_fn"] is nn.ReLU
    assert kw["policy_kwargs"]["optimizer_class"] is torch.optim.Adam
    assert kw["train_freq"] == (1, "step") and kw["gradient_steps"] == 1
    with pytest.raises(TypeError, match="unknown DDPGConfig option"):
        DDPGConfig.from_mapping({"lr": 1e-3})
    with pytest.raises(ValueError, match="optimizer"):
        DDPGConfig(optimizer="adagrad")


def test_subclass_with_new_parts_off_reproduces_plain_sb3_ddpg():
    weights = []
    for cls in (stable_baselines3.DDPG, DDPG):
        torch.manual_seed(123)
        env = Monitor(gym.make("Pendulum-v1"))
        model = cls("MlpPolicy", env, seed=5, learning_starts=20, batch_size=16, buffer_size=500,
                    policy_kwargs={"net_arch": [16, 16]})  # fmt: skip
        model.learn(total_timesteps=60)
        assert model._n_updates > 0
        weights.append({k: v.clone() for k, v in model.policy.state_dict().items()})
        env.close()
    plain, ours = weights
    assert plain.keys() == ours.keys()
    for k in plain:
        assert torch.equal(plain[k], ours[k]), k


def test_actor_and_critic_keep_their_own_learning_rates():
    env = Monitor(gym.make("Pendulum-v1"))
    model = DDPG("MlpPolicy", env, seed=0, learning_rate=1e-4, actor_learning_rate=1e-5, learning_starts=10,
                 batch_size=8, buffer_size=200, policy_kwargs={"net_arch": [8]})  # fmt: skip
    model.learn(total_timesteps=30)
    assert model._n_updates > 0
    assert [g["lr"] for g in model.actor.optimizer.param_groups] == [1e-5]
    assert [g["lr"] for g in model.critic.optimizer.param_groups] == [1e-4]


def _ln_actor():
    env = gym.make("Pendulum-v1")
    model = DDPG(LayerNormTD3Policy, env, seed=0, learning_starts=10, buffer_size=100,
                 policy_kwargs={"net_arch": [64, 64]})  # fmt: skip
    return model


def test_perturbed_actor_acts_differently_and_layer_norm_is_not_perturbed():
    model = _ln_actor()
    assert any(isinstance(m, nn.LayerNorm) for m in model.actor.modules())
    pn = ParameterNoise(initial_sigma=0.05)
    pert = pn.perturbed_copy(model.actor, torch.Generator().manual_seed(0))
    obs = torch.randn(32, 3)
    with torch.no_grad():
        assert not torch.allclose(model.actor(obs), pert(obs))
    for (name, p), q in zip(model.actor.named_parameters(), pert.parameters(), strict=True):
        ln = any(
            isinstance(m, nn.LayerNorm) and any(p is x for x in m.parameters()) for m in model.actor.modules()
        )
        assert torch.equal(p, q) == ln, name  # layer norm unchanged, everything else perturbed


def test_sigma_adapts_in_the_right_direction():
    pn = ParameterNoise(initial_sigma=0.1, target_distance=0.2)
    assert pn.adapt(0.5) == pytest.approx(0.1 / 1.01)  # too far: less noise
    pn2 = ParameterNoise(initial_sigma=0.1, target_distance=0.2)
    assert pn2.adapt(0.05) == pytest.approx(0.1 * 1.01)  # too close: more noise


@pytest.mark.parametrize("start", [0.001, 0.2])
def test_sigma_settles_where_the_distance_is_within_10_percent_of_the_target(start):
    model = _ln_actor()
    pn = ParameterNoise(initial_sigma=start, target_distance=0.1)
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(64, 3, generator=gen)
    dists = []
    for _ in range(900):
        d = pn.distance(model.actor, pn.perturbed_copy(model.actor, gen), obs)
        pn.adapt(d)
        dists.append(d)
    assert abs(np.mean(dists[-200:]) - 0.1) <= 0.01, np.mean(dists[-200:])


def test_switch_rule():
    sw = ExplorationSwitch(window=4, success_rate=0.5, max_episodes=10)
    assert not sw.fires([True, True, False])  # fewer than a window
    assert sw.fires([False, False, True, True, False, True])  # 3 of the last 4
    assert sw.fires([False] * 10)  # the episode cap
    assert not ExplorationSwitch(enabled=False).fires([True] * 50)


def test_state_transform_rounds_the_position_onto_the_grid_around_the_base():
    s = np.zeros(26)
    s[14:17] = (0.5004, -0.0013, 0.03)
    tr = StateTransform("all", grid=0.001)
    out = tr(s, np.array([0.5, 0.0]))
    np.testing.assert_allclose(out[14:16] * 0.01, [0.0, -0.001], atol=1e-12)  # (scale 10 mm)
    assert StateTransform("ft").size == 6 and StateTransform("ft_pos").size == 12
    with pytest.raises(ValueError, match="26-d"):
        tr(np.zeros(7), np.zeros(2))


def test_state_transform_is_continuous_across_the_euler_angle_wrap():
    """The tool points down, so the EE's extrinsic x angle alpha sits at +-pi and flips sign under
    a tilt of a fraction of a degree (measured on a training run's replay buffer: alpha in
    [-3.142, 3.142], std 3.03). Two states 2 mrad apart must stay close in the networks' input."""
    env = SnapFitEnv()
    try:
        obs, _ = env.reset(seed=0)
    finally:
        env.close()
    assert abs(abs(obs[17]) - np.pi) < 0.05  # the start orientation is at the wrap
    a, b = obs.copy(), obs.copy()
    a[17], b[17] = np.pi - 1e-3, -np.pi + 1e-3
    tr = StateTransform("all", grid=0.0)
    base = np.zeros(2)
    assert np.max(np.abs(tr(a, base) - tr(b, base))) < 1e-2
    np.testing.assert_allclose(tr(a, base)[17], -1e-3, atol=1e-12)  # alpha about the tool-down pi


def test_agent_switches_to_parameter_noise_and_evaluates_the_unperturbed_actor():
    ag = DDPGAgent({**_SMALL, "switch_max_episodes": 2}, seed=0)
    recs = ag.learn(SnapFitEnv, None, Budget(episodes=4))
    m = ag.model
    assert len(recs) == 4 and m.switch_episode == 2
    assert [r.metrics["param_noise"] for r in recs] == [0.0, 0.0, 1.0, 1.0]
    env = SnapFitEnv()
    obs, _ = env.reset(seed=99)
    ag._env, ag._base_xy = env, env.fixture_pos[:2].copy()
    a = ag.act(obs)
    x = torch.as_tensor(ag.transform(obs, env.fixture_pos[:2]), dtype=torch.float32)[None]
    with torch.no_grad():
        plain = m.policy.unscale_action(m.actor(x).numpy())[0]
        noisy = m.policy.unscale_action(m.perturbed_actor(x).numpy())[0]
    np.testing.assert_allclose(a, plain, rtol=1e-6, atol=1e-9)
    assert not np.allclose(a, noisy)
    assert env.action_space.contains(a)


def test_td3_corrections_are_off_by_default_and_set_by_the_variant_config():
    env = SnapFitEnv()
    try:
        plain = DDPGAgent(_SMALL, seed=0).build(env)
        assert len(plain.critic.q_networks) == 1 and plain.policy_delay == 1 and plain.target_noise_clip == 0
        td3 = DDPGAgent(
            {
                **_SMALL,
                "n_critics": 2,
                "policy_delay": 2,
                "target_policy_noise": 0.2,
                "target_noise_clip": 0.5,
            },
            seed=0,
        ).build(env)
        assert len(td3.critic.q_networks) == 2 and len(td3.critic_target.q_networks) == 2
        assert (td3.policy_delay, td3.target_policy_noise, td3.target_noise_clip) == (2, 0.2, 0.5)
    finally:
        env.close()
    with pytest.raises(ValueError, match="n_critics"):
        DDPGConfig(n_critics=0)


def test_the_episode_end_at_step_max_is_terminal_in_the_critic_target():
    """Seed 002 pays eq. 6's failure reward at the episode's end, step_max included (eq. 3: the
    return ends there). The env reports that end as ``truncated`` (gymnasium's time limit), which SB3
    would store as a timeout and bootstrap through (y = r + gamma Q'(s', mu'(s')) after the
    penalty). The critic's target must see it as terminal."""
    env = SnapFitEnv()
    try:
        m = DDPGAgent(_SMALL, seed=0).build(env)
        o = np.zeros((1, m.observation_space.shape[0]))
        a = np.zeros((1, 7))
        m.replay_buffer.add(o, o, a, np.array([-1.0]), np.array([True]), [{"TimeLimit.truncated": True}])
        batch = m.replay_buffer.sample(1)
        assert float(batch.dones[0, 0]) == 1.0
    finally:
        env.close()


def test_checkpoint_is_weights_only_and_resume_repeats_the_uninterrupted_run(tmp_path):
    cfg = {**_SMALL, "switch_max_episodes": 2}
    full = DDPGAgent({**cfg, "checkpoint_dir": str(tmp_path / "a")}, seed=3)
    rec_full = full.learn(SnapFitEnv, None, Budget(episodes=4))
    part = DDPGAgent({**cfg, "checkpoint_dir": str(tmp_path / "b")}, seed=3)
    part.learn(SnapFitEnv, None, Budget(episodes=3))
    state = load_checkpoint(tmp_path / "b" / "last.pt")  # weights_only=True inside
    assert state["agent"]["exploration"]["exploration"] == "param"
    resumed = DDPGAgent({**cfg, "checkpoint_dir": str(tmp_path / "b")}, seed=3)
    rec_res = resumed.learn(SnapFitEnv, None, Budget(episodes=4))
    assert resumed.resumed_from == 3
    drop = {"duration_s"}
    for a, b in zip(rec_full, rec_res, strict=True):
        da, db = ({k: v for k, v in r.as_dict().items() if k not in drop} for r in (a, b))
        assert json.dumps(da, sort_keys=True) == json.dumps(db, sort_keys=True)  # (NaN-aware)
    for k, v in full.model.policy.state_dict().items():
        assert torch.equal(v, resumed.model.policy.state_dict()[k]), k
