"""K chosen by each selection criterion on recorded demonstration sets (seed 000 experiment).

For every LeRobot dataset given (e.g. the ``dataset`` folders of an experiment's jobs, one per
demonstration set), keeps the demonstrations a run fits (the failed ones dropped, as
``dataset.require_success`` does: :func:`lfd_torch.eval.pipeline.successful_demonstrations`), fits the
position models of the two-phase policy (approaching and assembling
TP-GMM) and of the single TP-GMM baseline with ``criterion = bic, aic, heldout`` and prints the chosen
K; with ``--densities`` also at other resampling densities (points per demonstration and phase), the
figure that shows whether a criterion depends on how densely the demonstrations are resampled.

Run: ``.venv/bin/python experiments/kselect_table.py DATASET [DATASET ...] [--densities 50 100 200]``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+", type=Path)
    ap.add_argument("--criteria", nargs="+", default=["bic", "aic", "heldout"])
    ap.add_argument("--densities", nargs="+", type=int, default=[100], help="points per demo and phase")
    ap.add_argument("--baseline", action="store_true", help="also the single TP-GMM baseline (tpgmm_bic)")
    args = ap.parse_args(argv)
    import torch

    from lfd_torch.data import DemonstrationSet
    from lfd_torch.eval.pipeline import successful_demonstrations
    from lfd_torch.policies import make_policy

    torch.set_num_threads(1)
    print(
        "| set | demos used (of) | criterion | points per demo | K approaching | K assembling |"
        + (" K baseline |" if args.baseline else "")
    )
    print("|---|---:|---|---:|---:|---:|" + ("---:|" if args.baseline else ""))
    for path in args.datasets:
        recorded = DemonstrationSet.from_lerobot(path)
        demos = successful_demonstrations(recorded)
        for crit in args.criteria:
            for n in args.densities:
                sel = {"criterion": crit}
                two = make_policy("two_phase", n_approach=n, n_assembly=n, approach=sel, assembly=sel)
                two.fit(demos)
                label = next((p for p in path.parts if p.startswith("seed_")), path.name)
                row = f"| {label} | {len(demos)} ({len(recorded)}) | {crit} | {n} | "
                row += f"{two.fit_info['k_approach']} | {two.fit_info['k_assembly']} |"
                if args.baseline:
                    base = make_policy("tpgmm_bic", n_points=2 * n, criterion=crit).fit(demos)
                    row += f" {base.fit_info['k']} |"
                print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
