"""Experiment infrastructure: structured configs, rollout runner, conditions, results, comparison.

* :mod:`~lfd_torch.eval.config` -- the Hydra schema (registered in the ConfigStore on import);
* :mod:`~lfd_torch.eval.conditions` -- the conditions registry (PCB: retrieval / novel-initial /
  novel-goal; peg: angular_error / peg_start);
* :mod:`~lfd_torch.eval.rollout` -- one policy episode in simulation, measured;
* :mod:`~lfd_torch.eval.results` -- the ``results.json`` schema, provenance, resume log;
* :mod:`~lfd_torch.eval.pipeline` -- one run: demos -> LeRobot -> learn -> rollouts -> results + plots;
* :mod:`~lfd_torch.eval.compare` -- a sweep's runs -> markdown table + CSV (paper numbers beside);
* :mod:`~lfd_torch.eval.plots` -- ellipsoids over demonstrations, demonstrated vs generated paths;
* :mod:`~lfd_torch.eval.callbacks` -- Hydra callback that runs ``compare`` when a multirun ends.
"""

from lfd_torch.eval.config import CONDITIONS, ExperimentConfig, register_configs
from lfd_torch.eval.results import REQUIRED_EPISODE_KEYS, SCHEMA_VERSION, EpisodeRecord, RunResults

register_configs()

__all__ = [
    "CONDITIONS",
    "REQUIRED_EPISODE_KEYS",
    "SCHEMA_VERSION",
    "EpisodeRecord",
    "ExperimentConfig",
    "RunResults",
    "register_configs",
]
