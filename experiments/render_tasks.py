"""Render each simulated assembly task to PNG (headless, 640 x 480) for the README, after a seeded reset.

Run:  .venv/bin/python experiments/render_tasks.py [--out docs/images]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

import lfd_torch.sim  # noqa: E402,F401  (registers the envs)
from lfd_torch.sim.render import write_png  # noqa: E402

TASKS = {
    "pcb_insertion": "lfd_torch/PCBInsertion-v0",
    "peg_in_hole": "lfd_torch/PegInHole-v0",
    "snap_fit": "lfd_torch/SnapFit-v0",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/images")
    args = ap.parse_args()
    out = Path(args.out)
    for name, env_id in TASKS.items():
        env = gym.make(env_id, render_mode="rgb_array")
        env.reset(seed=0)
        path = write_png(out / f"{name}.png", env.render())
        env.close()
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
