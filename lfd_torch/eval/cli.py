"""The experiments' Hydra entry point inside the package (same as ``experiments/run.py``).

    python -m lfd_torch.eval.cli experiment=two_phase_vs_tpgmm_quick

works from any directory once lfd_torch is installed (or on ``PYTHONPATH``): the configs are read from
``pkg://lfd_torch.conf`` (the repository's ``conf/``, installed as ``lfd_torch/conf``).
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

__all__ = ["main"]


@hydra.main(version_base="1.3", config_path="pkg://lfd_torch.conf", config_name="config")
def main(cfg: DictConfig) -> float:
    """Run one job (:func:`lfd_torch.eval.pipeline.run_experiment`); returns its success rate."""
    from lfd_torch.eval.pipeline import run_experiment

    res = run_experiment(cfg, HydraConfig.get().runtime.output_dir)
    n = len(res.episodes)
    return sum(e.success for e in res.episodes) / n if n else 0.0


if __name__ == "__main__":
    main()
