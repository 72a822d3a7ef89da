"""A small SAC training job for the resume test (run as a subprocess: ``python sac_job.py OUT CKPT N``).

Writes ``OUT/records.json`` and ``OUT/weights.pt`` (the policy's state dict) when it finishes.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import torch

from lfd_torch.eval.method import Budget
from lfd_torch.rl.sac import SACAgent
from lfd_torch.sim.tasks import PegInHoleEnv

#: few episodes, few gradient steps, short episodes (3 s = 6 policy steps)
JOB_CONFIG = {"gradient_steps": 4, "learning_starts": 8, "batch_size": 16, "progress": False}


def main(out: str, ckpt: str, episodes: int) -> None:
    logging.disable(logging.WARNING)
    agent = SACAgent({**JOB_CONFIG, "checkpoint_dir": ckpt, "checkpoint_every": 1}, seed=3)
    records = agent.learn(lambda: PegInHoleEnv(max_episode_time=3.0), None, Budget(episodes=episodes))
    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    (o / "records.json").write_text(json.dumps([r.as_dict() for r in records]))
    assert agent.model is not None
    torch.save({k: v.clone() for k, v in agent.model.policy.state_dict().items()}, o / "weights.pt")
    print("resumed_from", agent.resumed_from, flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
