"""One impedance gain rule (seed 000 sec. 3.2: ``k_ori = sqrt(k_pos)``, ``d_ori = sqrt(d_pos)``) shared by
the policies' commands, the command -> pose-action adapter and the env's pose action (issue 9 item 8)."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
import torch

from lfd_torch.policies import seed000_gains
from lfd_torch.policies.adapters import command_to_action
from lfd_torch.policies.base import Command
from lfd_torch.sim.controllers.cartesian_impedance import ImpedanceGains
from lfd_torch.sim.tasks import PCBInsertionEnv

K_VALUES = [3000.0, 3600.0, 4500.0, 5200.0, 6000.0]


def _command(k: float, gains: dict[str, float] | None) -> Command:
    return Command(torch.zeros(3, dtype=torch.float64), torch.tensor([0.0, 1, 0, 0]), k_pos=k, gains=gains)


@pytest.mark.parametrize("k", K_VALUES)
def test_policy_gains_are_the_controller_rule(k):
    assert seed000_gains(k) == asdict(ImpedanceGains.seed000(k))
    assert seed000_gains(k)["k_ori"] == math.sqrt(k)


@pytest.mark.parametrize("k", K_VALUES)
def test_command_with_seed000_gains_is_accepted_at_every_stiffness(k):
    action = command_to_action(_command(k, seed000_gains(k)))
    assert 0.0 <= action[13] <= 1.0


@pytest.fixture(scope="module")
def pcb_env():
    env = PCBInsertionEnv()
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("k", K_VALUES)
def test_env_applies_the_commanded_gains(pcb_env, k):
    """The gains the env's controller runs with after a pose action are those the command asked for."""
    env = pcb_env
    env.reset(seed=0)
    p, q = env.driver.ee_pose()
    cmd = Command(
        torch.as_tensor(p), torch.as_tensor(q), k_pos=k, gains=seed000_gains(k), wrench_ff=torch.zeros(6)
    )
    env.step(command_to_action(cmd))
    g = ImpedanceGains.seed000(k)
    np.testing.assert_allclose(
        np.diag(env.driver.controller.stiffness), [g.k_pos] * 3 + [g.k_ori] * 3, rtol=1e-12
    )
    np.testing.assert_allclose(
        np.diag(env.driver.controller.damping), [g.d_pos] * 3 + [g.d_ori] * 3, rtol=1e-12
    )
