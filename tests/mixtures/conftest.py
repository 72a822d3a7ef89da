"""Fixtures for the mixture tests: demonstration-like data (time + 3-D position)."""

from __future__ import annotations

import pytest
import torch


def make_demos(
    n_demos: int = 7, n_steps: int = 200, seed: int = 0, dtype: torch.dtype = torch.float64
) -> torch.Tensor:
    """(n_demos, n_steps, 4) curves [t, x, y, z] with per-demo variation and noise."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0, 1, n_steps, dtype=dtype)
    out = []
    for i in range(n_demos):
        a = 1.0 + 0.1 * torch.randn((), generator=g, dtype=dtype)
        noise = 0.01 * torch.randn(n_steps, 3, generator=g, dtype=dtype)
        pos = torch.stack([torch.sin(3 * t) * a, torch.cos(2 * t) + 0.05 * i, t**2], -1) + noise
        out.append(torch.cat([t.unsqueeze(-1), pos], -1))
    return torch.stack(out)


@pytest.fixture(scope="session")
def demos() -> torch.Tensor:
    return make_demos()


@pytest.fixture(scope="session")
def demo_points(demos: torch.Tensor) -> torch.Tensor:
    return demos.reshape(-1, 4)
