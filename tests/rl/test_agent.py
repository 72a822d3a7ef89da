"""The shared SB3 agent base (lfd_torch.rl.agent): SAC's and DDPG's configs reject the same bad inputs
with the same messages (each naming its own class), keep the same run settings and tell hyper-parameters
from run settings alike; the agents' life-cycle errors name the agent's own class."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from lfd_torch.eval.method import Budget
from lfd_torch.rl.agent import RUN_FIELDS, AgentConfig
from lfd_torch.rl.ddpg import DDPGAgent, DDPGConfig
from lfd_torch.rl.model_accelerated import SACGPAgent
from lfd_torch.rl.sac import SACAgent, SACConfig

_CONFIGS = (SACConfig, DDPGConfig)

_BAD = [
    {"batch_size": 0},
    {"buffer_size": 0},
    {"torch_threads": 0},
    {"gradient_steps": -1},
    {"learning_starts": -1},
    {"checkpoint_every": -1},
    {"eval_every": -1},
    {"hidden_sizes": ()},
    {"hidden_sizes": (32, 0)},
    {"tau": 0.0},
    {"tau": 1.5},
    {"gamma": 0.0},
    {"gamma": 1.01},
]


def _message(cls: type, overrides: dict) -> str:
    with pytest.raises(ValueError) as err:
        cls.from_mapping(overrides)
    return str(err.value)


@pytest.mark.parametrize("bad", _BAD, ids=lambda b: "-".join(f"{k}={v}" for k, v in b.items()))
def test_both_configs_reject_the_same_bad_input_with_the_same_message(bad):
    sac, ddpg = (_message(cls, bad) for cls in _CONFIGS)
    (name,) = bad
    assert sac.startswith(f"SACConfig.{name} ") and ddpg.startswith(f"DDPGConfig.{name} ")
    assert sac.replace("SACConfig", "DDPGConfig") == ddpg


def test_both_configs_share_the_run_settings_and_from_mapping():
    run = [f.name for f in fields(AgentConfig)]
    for cls in _CONFIGS:
        names = [f.name for f in fields(cls)]
        assert names[: len(run)] == run  # the base's run settings, then the algorithm's own fields
        assert set(cls().hyper_parameters()) == set(names) - RUN_FIELDS
        base = {"batch_size": 8, "log_dir": "x"}
        cfg = cls.from_mapping(base)
        assert (cfg.batch_size, cfg.log_dir, cfg.gradient_steps) == (8, "x", cls().gradient_steps)
        assert base == {"batch_size": 8, "log_dir": "x"}  # the caller's mapping is not changed
        with pytest.raises(TypeError, match=rf"unknown {cls.__name__} option\(s\) \['nope'\]"):
            cls.from_mapping({"nope": 1})
        assert cls(log_formats=["csv"]).log_formats == ("csv",)
        assert cls(hidden_sizes=[8.0, 4]).hidden_sizes == (8, 4)


@pytest.mark.parametrize("agent_cls", [SACAgent, DDPGAgent, SACGPAgent])
def test_life_cycle_errors_name_the_agent(agent_cls):
    agent = agent_cls({"progress": False}, seed=0)
    me = agent_cls.__name__
    with pytest.raises(RuntimeError, match=f"^{me}.act: no trained model"):
        agent.act(np.zeros(26))
    with pytest.raises(RuntimeError, match=f"^{me}.save_checkpoint: nothing to save"):
        agent.save_checkpoint("unused.pt")
    with pytest.raises(ValueError, match=f"^{me}.learn needs a finite budget"):
        agent.learn(lambda: None, None, Budget())
    other = DDPGConfig() if agent_cls is not DDPGAgent else SACConfig()
    want = agent_cls.config_class.__name__
    with pytest.raises(TypeError, match=f"config must be a {want} or a mapping, got {type(other).__name__}"):
        agent_cls(other)
