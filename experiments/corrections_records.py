"""Episode records of both correction policies, for comparing a refactor's before and after exactly.

Two demonstration sets (run seeds 0 and 1, 5 demonstrations on the 2 mm prototype), six policies
(joint space: corrections, re-demonstration, none; TP-GMM: corrections with the default and with a
precise operator, none), trained in the 0.5 mm receptacle so that corrections, re-demonstrations
and force aborts happen, then 3 starts and 3 moved receptacles each. Writes every record (without
its wall-clock timings) and the run extensions as JSON; compare two files with ``cmp``. The shared
corrections base (issue 13) was checked this way: 104 records, byte-identical before and after.

    PYTHONPATH=. python experiments/corrections_records.py /tmp/before.json
"""

import json
import sys
from pathlib import Path

import torch

from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.method import Budget, RunContext
from lfd_torch.eval.rollout import run_episode
from lfd_torch.policies.corrections import CorrectionGMMPolicy
from lfd_torch.policies.corrections_tp import CorrectionTPGMMPolicy
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.tasks.insert_rotate import InsertRotateEnv

TIMING = {"wall_time_s", "reset_time_s", "act_time_s"}
PRECISE = {"bias": 0.0, "noise_position": 1e-4, "noise_yaw_deg": 0.1, "noise_joint": 1e-4}


def main(path: str) -> None:
    torch.set_num_threads(1)
    out = {}
    for seed in (0, 1):
        demos = record_demonstrations("insert_rotate", 5, seed=seed * 1000, fps=50.0, progress=False)
        cases = [
            ("corrections_std", CorrectionGMMPolicy, dict(sigma_x_form="std", max_corrections=3), "joint"),
            (
                "redemonstration",
                CorrectionGMMPolicy,
                dict(strategy="redemonstration", max_corrections=2),
                "joint",
            ),
            ("no_correction", CorrectionGMMPolicy, dict(strategy="none"), "joint"),
            ("tpgmm_corrections", CorrectionTPGMMPolicy, dict(max_corrections=3), "pose"),
            ("tpgmm_precise", CorrectionTPGMMPolicy, dict(max_corrections=5, operator=PRECISE), "pose"),
            ("tpgmm_no_correction", CorrectionTPGMMPolicy, dict(strategy="none"), "pose"),
        ]
        for name, cls, kw, mode in cases:
            pol = cls(**kw)
            pol.begin_run(RunContext(output_dir=Path("."), seed=seed))
            recs = pol.learn(lambda m=mode: InsertRotateEnv(clearance=0.0005, action_mode=m), demos, Budget())
            env = InsertRotateEnv(clearance=0.0005, action_mode=mode)
            for cond in ("insert_rotate_start", "insert_rotate_novel_target"):
                for sp in make_episode_specs(cond, env=env, run_seed=seed, n_episodes=3):
                    tr = run_episode(env, pol, sp, seed=seed, stage="eval", settle_time=0.5)
                    recs.append(tr.record)
                    recs[-1].extras["trace_keys"] = sorted(tr.data)  # the plots' inputs too
            env.close()
            rows = []
            for r in recs:
                d = r.as_dict()
                d["extras"] = {k: v for k, v in d["extras"].items() if k not in TIMING}
                rows.append(d)
            ext = pol.run_extensions()
            out[f"{name}/seed_{seed}"] = {"records": rows, "extensions": ext}
            print(
                name,
                seed,
                [(r["failure_reason"], r["metrics"]["corrections_used"]) for r in rows[:4]],
                flush=True,
            )
    Path(path).write_text(json.dumps(out, indent=1, sort_keys=True, default=str))


if __name__ == "__main__":
    main(sys.argv[1])
