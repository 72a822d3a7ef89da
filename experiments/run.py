"""Hydra entry point of the experiments: one (method, seed) per job, or a whole sweep.

    python experiments/run.py experiment=two_phase_vs_tpgmm_quick   # quick sweep (< 5 min, 2 cores)
    python experiments/run.py experiment=two_phase_vs_tpgmm         # full sweep: 4 methods x 5 seeds
    python experiments/run.py method=tpgmm_k8 seed=3                # one run
    python experiments/run.py -m method=two_phase,tpgmm_k13 seed=0,1,2 launcher=joblib
    python experiments/run.py experiment=two_phase_vs_tpgmm launcher=slurm hydra.launcher.partition=cpu
    python experiments/run.py --cfg job experiment=two_phase_vs_tpgmm  # print the composed config

Configs ship inside the package (``lfd_torch/conf``, found through ``pkg://lfd_torch.conf``), so this
script works from a checkout and from an installed package alike. What a job does:
:func:`lfd_torch.eval.pipeline.run_experiment`; the aggregation at the end of a multirun:
:class:`lfd_torch.eval.callbacks.CompareOnMultirunEnd` (or ``experiments/compare.py DIR``).
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HOME", os.path.join(tempfile.gettempdir(), "lfd_torch_hf_home"))
os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

import lfd_torch.eval  # noqa: E402,F401 - registers the structured config schema


@hydra.main(version_base="1.3", config_path="pkg://lfd_torch.conf", config_name="config")
def main(cfg: DictConfig) -> float:
    """Run one job; returns its success rate (for sweepers that optimise a value)."""
    from lfd_torch.eval.pipeline import run_experiment

    res = run_experiment(cfg, HydraConfig.get().runtime.output_dir)
    n = len(res.episodes)
    return sum(e.success for e in res.episodes) / n if n else 0.0


if __name__ == "__main__":
    main()
