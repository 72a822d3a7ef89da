"""One fast SAC job of ``experiment=sac_peg_quick`` through the runner, for the resume test (run as a
subprocess: ``python sac_peg_job.py OUT``; the overrides are the fast variant's, with 4 training
episodes so that a kill can land between checkpoints)."""

from __future__ import annotations

import logging
import sys

from hydra import compose, initialize_config_module

import lfd_torch.eval  # noqa: F401 - registers the schema
from lfd_torch.eval.pipeline import run_experiment

OVERRIDES = [
    "experiment=sac_peg_quick",
    "method=sac",
    "env.max_episode_time=2.0",
    "budget.episodes=4",
    "eval.condition_params.angular_error.angles_deg=[0,6]",
    "eval.condition_params.angular_error.episodes_per_angle=1",
    "eval.periodic.every=2",
    "eval.periodic.params.n_episodes=1",
    "eval.progress=false",
    "eval.plots=false",
    "method.params.config.gradient_steps=2",
    "method.params.config.learning_starts=4",
    "method.params.config.batch_size=4",
    "method.params.config.progress=false",
]


def main(out: str) -> None:
    logging.disable(logging.WARNING)
    with initialize_config_module(version_base="1.3", config_module="lfd_torch.conf"):
        cfg = compose("config", overrides=OVERRIDES)
    res = run_experiment(cfg, out)
    print("complete", res.complete, flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
