"""Hydra entry point of the experiments: one (method, seed) per job, or a whole sweep.

    python experiments/run.py experiment=two_phase_vs_tpgmm_quick   # quick sweep (< 5 min, 2 cores)
    python experiments/run.py experiment=two_phase_vs_tpgmm         # full sweep: 4 methods x 5 seeds
    python experiments/run.py method=tpgmm_k8 seed=3                # one run
    python experiments/run.py -m method=two_phase,tpgmm_k13 seed=0,1,2 launcher=joblib
    python experiments/run.py experiment=two_phase_vs_tpgmm launcher=slurm hydra.launcher.partition=cpu
    python experiments/run.py --cfg job experiment=two_phase_vs_tpgmm  # print the composed config

Configs live at the repository's top level (``conf/``) and install as the package ``lfd_torch.conf``
(found through ``pkg://lfd_torch.conf``; in a checkout ``lfd_torch/__init__.py`` maps it to ``conf/``),
so this script works from a checkout and from an installed package alike. What a job does:
:func:`lfd_torch.eval.pipeline.run_experiment`; the aggregation at the end of a multirun:
:class:`lfd_torch.eval.callbacks.CompareOnMultirunEnd` (or ``experiments/compare.py DIR``).
"""

from __future__ import annotations

from lfd_torch.eval.cli import main  # the entry point lives in the package (also `lfd-experiment`)

if __name__ == "__main__":
    main()
