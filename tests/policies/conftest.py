"""Fixtures for the policy tests: one set of simulated PCB demonstrations and fitted policies per session.

The demonstrations come from ``lfd_torch.sim.record_demonstrations("pcb_insertion", 9, seed=0)`` (the
paper's 9 episodes; about 10 s to record). MuJoCo is a required dependency: a broken simulator fails
these tests instead of being replaced by other data.
"""

from __future__ import annotations

import pytest
import torch

from lfd_torch.data import DemonstrationSet, synthetic_set
from lfd_torch.policies import SingleTPGMMPolicy, TwoPhasePolicy, make_policy
from lfd_torch.sim import record_demonstrations


@pytest.fixture(scope="session")
def pcb_demos() -> DemonstrationSet:
    return record_demonstrations("pcb_insertion", 9, seed=0, progress=False)


@pytest.fixture(scope="session")
def synthetic_demos() -> DemonstrationSet:
    return synthetic_set(6, num_steps=(180, 240), seed=1, dtype=torch.float64)


@pytest.fixture(scope="session")
def two_phase(pcb_demos: DemonstrationSet) -> TwoPhasePolicy:
    pol = make_policy("two_phase").fit(pcb_demos)
    assert isinstance(pol, TwoPhasePolicy)
    return pol


@pytest.fixture(scope="session")
def tpgmm_k8(pcb_demos: DemonstrationSet) -> SingleTPGMMPolicy:
    pol = make_policy("tpgmm_k8").fit(pcb_demos)
    assert isinstance(pol, SingleTPGMMPolicy)
    return pol
