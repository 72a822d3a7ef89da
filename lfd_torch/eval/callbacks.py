"""Hydra callback: aggregate the sweep into ``comparison.md`` / ``comparison.csv`` when a multirun ends.

Enabled in ``conf/config.yaml`` (``hydra.callbacks.compare``); it runs in the launching
process after every launcher (joblib, submitit, Ray) has returned its jobs, reads the sweep
directory's ``results.json`` files and prints the table.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

__all__ = ["CompareOnMultirunEnd"]

log = logging.getLogger(__name__)


class CompareOnMultirunEnd(Callback):
    """Writes the comparison table of ``hydra.sweep.dir`` and prints it (``print_table``)."""

    def __init__(self, print_table: bool = True) -> None:
        self.print_table = print_table

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from lfd_torch.eval.compare import compare_dir

        sweep = Path(str(config.hydra.sweep.dir))
        if not sweep.exists():
            return
        md, rows = compare_dir(sweep)
        msg = f"comparison of {sweep} ({len(rows)} rows) -> {sweep / 'comparison.md'}\n{md}"
        if self.print_table:
            print(msg, flush=True)
        else:
            log.info(msg)
