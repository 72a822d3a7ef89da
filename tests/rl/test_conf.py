"""The RL yaml configs compose under the experiment schema and build the agents with their defaults."""

from __future__ import annotations

import importlib
from dataclasses import asdict

import numpy as np
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from lfd_torch.rl.impedance import ImpedanceBaseline, ImpedanceConfig
from lfd_torch.rl.sac import SACAgent, SACConfig
from lfd_torch.sim.tasks import PegInHoleEnv, PegWorkspace


def _compose(*overrides):
    with initialize_config_module(config_module="lfd_torch.conf", version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _build(method_cfg):
    mod, _, cls = method_cfg.target.partition(":")
    params = OmegaConf.to_container(method_cfg.params, resolve=True)
    return getattr(importlib.import_module(mod), cls)(**params)


def test_sac_yaml_is_seed003_table1():
    cfg = _compose("method=sac", "env=peg_in_hole", "seed=7")
    agent = _build(cfg.method)
    assert isinstance(agent, SACAgent) and agent.seed == 7 and agent.name == cfg.method.name == "sac"
    assert asdict(agent.config) == asdict(SACConfig())


def test_sac_scaled_yaml_differs_from_table1_only_in_alpha0_and_the_state_scale():
    cfg = _compose("method=sac_scaled", "env=peg_in_hole", "seed=3")
    agent = _build(cfg.method)
    assert agent.name == cfg.method.name == "sac_scaled" and agent.seed == 3
    diff = {k: v for k, v in asdict(agent.config).items() if v != asdict(SACConfig())[k]}
    assert set(diff) == {"ent_coef_init", "observation_scale"}
    assert agent.config.ent_coef_init == 0.005
    e = cfg.env
    np.testing.assert_allclose(
        agent.config.observation_scale,
        [1 / e.force_limit] * 3 + [1 / 4.0] * 2 + [1 / e.task_kwargs.goal_depth] * 2,
    )


def test_impedance_yaml_builds_the_fixed_force_baseline():
    cfg = _compose("method=impedance", "env=peg_in_hole")
    m = _build(cfg.method)
    assert isinstance(m, ImpedanceBaseline) and m.config == ImpedanceConfig()
    np.testing.assert_array_equal(m.act(None), [0.0, 0.0, 25.0, 0.0, 0.0])


def test_peg_env_yaml_builds_the_default_task():
    cfg = _compose("env=peg_in_hole")
    e = cfg.env
    kw = OmegaConf.to_container(e.task_kwargs, resolve=True)
    env = PegInHoleEnv(
        **kw, policy_rate=e.policy_rate, max_episode_time=e.max_episode_time, force_limit=e.force_limit
    )
    ref = PegInHoleEnv()
    assert env.n_max == ref.n_max == 60 and env.workspace == PegWorkspace() == ref.workspace
    assert (
        env.peg == ref.peg and env.goal_depth == ref.goal_depth and env.cfg.force_limit == ref.cfg.force_limit
    )
    env.close()
    ref.close()


def test_sac_gp_yaml_is_plain_sac_table1_plus_the_acceleration_defaults():
    from lfd_torch.rl.model_accelerated import ModelAccelerationConfig, SACGPAgent

    cfg = _compose("method=sac_gp", "env=peg_in_hole", "seed=3")
    agent = _build(cfg.method)
    assert isinstance(agent, SACGPAgent) and agent.seed == 3 and agent.name == cfg.method.name == "sac_gp"
    assert asdict(agent.config) == asdict(SACConfig())  # the same SAC settings as method=sac
    assert agent.acceleration == ModelAccelerationConfig()
    a = agent.acceleration
    assert (a.horizon, a.lam, a.imagination, a.gp_window) == (4, 0.8, 3, 400)  # Table 1, sec. 5.1


def test_sac_gp_scaled_yaml_is_sac_gp_with_sac_scaled_settings():
    gp = _build(_compose("method=sac_gp", "env=peg_in_hole", "seed=3").method)
    scaled = _build(_compose("method=sac_scaled", "env=peg_in_hole", "seed=3").method)
    agent = _build(_compose("method=sac_gp_scaled", "env=peg_in_hole", "seed=3").method)
    assert agent.name == "sac_gp_scaled" and agent.seed == 3
    assert asdict(agent.config) == asdict(scaled.config)  # alpha_0 0.005 and the state scale
    assert agent.acceleration == gp.acceleration


def test_sac_gp_critic_yaml_is_sac_gp_with_critic_only_imagined_updates():
    from dataclasses import replace

    gp = _build(_compose("method=sac_gp", "env=peg_in_hole", "seed=3").method)
    agent = _build(_compose("method=sac_gp_critic", "env=peg_in_hole", "seed=3").method)
    assert agent.name == "sac_gp_critic" and asdict(agent.config) == asdict(gp.config)
    assert agent.acceleration == replace(gp.acceleration, imagined_update="critic")
    assert gp.acceleration.imagined_update == "full"  # Algorithm 1


def test_sac_gp_experiments_compose_and_validate():
    from lfd_torch.eval.config import validate_config

    for name, episodes in (("sac_gp_peg_quick", 12), ("sac_gp_peg", 135)):
        cfg = _compose(f"experiment={name}", "method=sac_gp")
        out = validate_config(cfg)
        assert out.name == name and out.env.task == "peg_in_hole" and out.budget.episodes == episodes
        assert any("criterion" in t for t in out.tags)
        assert isinstance(_build(cfg.method), SACAgent)
