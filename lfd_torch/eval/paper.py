"""Seed 000's reported numbers (real robot, PCB assembly) to print beside ours.

Table 1 (retrieval, 9 episodes): generated position trajectory lengths [m]; "Fail" = unexpected
collision while tracking. Table 2 (initial-pose generalisation, 4 episodes): lengths [m]; the paper
reports no failures there (success not tabulated). There is no BIC-selected single TP-GMM in the paper.
"""

from __future__ import annotations

import statistics

__all__ = ["PAPER_LENGTHS", "PAPER_FAILS", "paper_summary"]

PAPER_LENGTHS: dict[tuple[str, str], list[float]] = {
    ("two_phase", "retrieval"): [0.7022, 0.7043, 0.9031, 0.9066, 0.7575, 0.8513, 1.0352, 0.941, 0.8503],
    ("tpgmm_k8", "retrieval"): [0.7338, 0.7403, 0.8876, 0.9043, 0.7551, 0.8246, 0.9961, 0.9241, 0.852],
    ("tpgmm_k13", "retrieval"): [0.7569, 0.7687, 0.9457, 0.9167, 0.8904, 0.8845, 1.0395, 0.9504, 0.9262],
    ("two_phase", "novel_initial"): [0.8914, 0.846, 0.9149, 0.8426],
    ("tpgmm_k8", "novel_initial"): [1.118, 1.1525, 1.1006, 1.0866],
    ("tpgmm_k13", "novel_initial"): [1.1251, 1.1505, 1.096, 1.0772],
}

#: failed episodes (Table 1's "Fail" marks); None where the paper gives no success information
PAPER_FAILS: dict[tuple[str, str], int | None] = {
    ("two_phase", "retrieval"): 0,
    ("tpgmm_k8", "retrieval"): 5,
    ("tpgmm_k13", "retrieval"): 0,
    ("two_phase", "novel_initial"): None,
    ("tpgmm_k8", "novel_initial"): None,
    ("tpgmm_k13", "novel_initial"): None,
}


def paper_summary(method: str, condition: str) -> dict[str, str]:
    """``{"paper_success": "9/9 (100%)", "paper_length": "0.850 +- 0.110"}`` or dashes."""
    lengths = PAPER_LENGTHS.get((method, condition))
    if lengths is None:
        return {"paper_success": "-", "paper_length": "-"}
    n = len(lengths)
    fails = PAPER_FAILS.get((method, condition))
    succ = "-" if fails is None else f"{n - fails}/{n} ({100.0 * (n - fails) / n:.0f}%)"
    return {
        "paper_success": succ,
        "paper_length": f"{statistics.mean(lengths):.3f} ± {statistics.stdev(lengths):.3f}",
    }
