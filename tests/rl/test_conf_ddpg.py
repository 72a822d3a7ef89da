"""The seed 002 configs compose under the experiment schema: the DDPG method yaml is DDPGConfig's
defaults, the snap-fit env yaml the env's defaults, the experiments name the snap-fit conditions."""

from __future__ import annotations

import importlib
from dataclasses import asdict

from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.rl.ddpg import DDPGAgent, DDPGConfig
from lfd_torch.sim.tasks import SnapFitEnv


def _compose(*overrides):
    with initialize_config_module(config_module="lfd_torch.conf", version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_ddpg_yaml_is_seed002_settings():
    cfg = _compose("method=ddpg", "env=snap_fit", "seed=4")
    mod, _, cls = cfg.method.target.partition(":")
    agent = getattr(importlib.import_module(mod), cls)(
        **OmegaConf.to_container(cfg.method.params, resolve=True)
    )
    assert isinstance(agent, DDPGAgent) and agent.seed == 4
    assert asdict(agent.config) == asdict(DDPGConfig())


def test_snap_fit_env_yaml_is_the_env_default():
    e = _compose("env=snap_fit").env
    env = SnapFitEnv(
        policy_rate=e.policy_rate, max_episode_time=e.max_episode_time, force_limit=e.force_limit
    )
    ref = SnapFitEnv()
    assert env.cfg == ref.cfg and env.step_max == 20


def test_experiments_compose_and_their_conditions_build():
    quick = _compose("experiment=ddpg_snap_fit_quick")
    full = _compose("experiment=ddpg_snap_fit")
    assert full.budget.episodes == 1200 and quick.budget.episodes < 50
    assert quick.method.params.config.switch_max_episodes < quick.budget.episodes  # the switch fires
    env = SnapFitEnv()
    specs = make_episode_specs("snap_positions", env=env, run_seed=0, episodes_per_position=2)
    assert [s.description["group"] for s in specs] == ["position 1", "position 2", "position 3"] * 2
    obs, _ = env.reset(seed=specs[1].seed, options=specs[1].reset_options())
    assert abs(env.fixture_pos[0] - 0.52) < 1e-9


def test_ddpg_td3_yaml_differs_from_the_paper_settings_only_in_the_td3_corrections():
    cfg = _compose("method=ddpg_td3", "env=snap_fit")
    agent = DDPGAgent(**OmegaConf.to_container(cfg.method.params, resolve=True))
    assert agent.name == "ddpg_td3"
    ours, paper = asdict(agent.config), asdict(DDPGConfig())
    changed = {k for k in paper if ours[k] != paper[k]}
    assert changed == {"n_critics", "policy_delay", "target_policy_noise", "target_noise_clip"}
    assert (ours["n_critics"], ours["policy_delay"]) == (2, 2)
    exp = _compose("experiment=ddpg_snap_fit_td3")
    assert exp.name == "ddpg_snap_fit_td3" and exp.budget.episodes == 1200


def test_ddpg_demo_yaml_is_the_paper_settings_plus_the_demonstrations():
    from lfd_torch.rl.ddpg_demo import DDPGDemoAgent

    cfg = _compose("method=ddpg_demo", "env=snap_fit")
    mod, _, cls = cfg.method.target.partition(":")
    agent = getattr(importlib.import_module(mod), cls)(
        **OmegaConf.to_container(cfg.method.params, resolve=True)
    )
    assert isinstance(agent, DDPGDemoAgent) and agent.name == "ddpg_demo"
    ours, paper = asdict(agent.config), asdict(DDPGConfig())
    assert {k for k in ours if k not in paper or ours[k] != paper[k]} == {
        "demo_episodes", "demo_down", "demo_batch_fraction", "bc_weight", "q_filter", "demo_pretrain_steps",
    }  # fmt: skip
    assert ours["demo_episodes"] == 100
    exp = _compose("experiment=ddpg_snap_fit_demo")
    assert exp.name == "ddpg_snap_fit_demo" and exp.budget.episodes == 1200
    assert exp.eval.conditions == ["snap_start", "snap_positions"]
