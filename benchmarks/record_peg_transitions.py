"""Record real peg-in-hole transitions for the GP benchmark and the GP-quality check (seed 003 sec. 5.1 MDP).

Episodes on ``lfd_torch/PegInHole-v0`` (force actions, ``hole_state`` observations) with three behaviour
policies in turn: uniform random actions in the action box, the pure impedance action
``[0, 0, 25, 0, 0]`` plus Gaussian noise (sd 1.5 N / 0.15 Nm, clipped to the box), and the plain
impedance action; initial angular error cycles through 0-6 deg. Writes
``benchmarks/data/peg_transitions.npz``: ``obs`` (n, 7), ``action`` (n, 5) [env units], ``next_obs``
(n, 7), ``reward`` (n,), ``terminated`` / ``truncated`` (n,), ``episode`` (n,), ``failure_reason`` (n,)
(str, the env's ``info`` at that step).

Usage: ``PYTHONPATH=. python benchmarks/record_peg_transitions.py [n_transitions]`` (default 800).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from lfd_torch.sim.tasks import PegInHoleEnv


def record(n_target: int = 800, seed: int = 0) -> dict[str, np.ndarray]:
    env = PegInHoleEnv(observation_mode="hole_state")
    rng = np.random.default_rng(seed)
    lo, hi = env.action_space.low, env.action_space.high
    nominal = np.array([0.0, 0.0, 25.0, 0.0, 0.0])
    sd = np.array([1.5, 1.5, 1.5, 0.15, 0.15])
    rows: dict[str, list] = {
        k: []
        for k in (
            "obs",
            "action",
            "next_obs",
            "reward",
            "terminated",
            "truncated",
            "episode",
            "failure_reason",
        )
    }
    ep = 0
    while len(rows["obs"]) < n_target:
        kind = ep % 3
        angle = float(ep % 7)
        obs, _ = env.reset(
            seed=seed * 10_000 + ep,
            options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": angle, "axis_deg": 37.0 * ep}},
        )
        done = False
        while not done:
            if kind == 0:
                a = rng.uniform(lo, hi)
            elif kind == 1:
                a = np.clip(nominal + sd * rng.standard_normal(5), lo, hi)
            else:
                a = nominal.copy()
            nxt, r, term, trunc, info = env.step(a)
            for k, v in (
                ("obs", obs),
                ("action", a),
                ("next_obs", nxt),
                ("reward", r),
                ("terminated", term),
                ("truncated", trunc),
                ("episode", ep),
                ("failure_reason", info["failure_reason"]),
            ):
                rows[k].append(v)
            obs, done = nxt, term or trunc
        print(
            f"episode {ep}: kind {kind}, {angle:g} deg, {len(rows['obs'])} transitions, "
            f"last reason {rows['failure_reason'][-1]}, success {info['success']}",
            flush=True,
        )
        ep += 1
    env.close()
    return {k: np.asarray(v) for k, v in rows.items()}


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 800
    data = record(n)
    out = Path(__file__).parent / "data" / "peg_transitions.npz"
    np.savez_compressed(out, **data)
    print(f"wrote {out}: {len(data['obs'])} transitions")
