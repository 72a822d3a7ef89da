"""Fixtures of the eval tests: a tiny demonstration set and the test-only replay policy on sys.path."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))


@pytest.fixture(scope="session")
def pcb_demos():
    from lfd_torch.sim import record_demonstrations

    return record_demonstrations("pcb_insertion", 2, seed=0, progress=False)


@pytest.fixture(scope="session")
def pcb_env():
    from omegaconf import OmegaConf

    from lfd_torch.eval.config import ExperimentConfig, MethodConfig
    from lfd_torch.eval.pipeline import make_env

    cfg = OmegaConf.structured(ExperimentConfig(method=MethodConfig(name="replay")))
    env = make_env(cfg)
    yield env
    env.close()
