"""Probe of the TP-GMM corrections (seed 001's TP extension) in a receptacle tighter than demonstrated.

Records 5 demonstrations (teacher seeds ``set * 1000 ..``) at ``--demo-clearance``, learns the
target-frame TP-GMM (``CorrectionTPGMMPolicy``) with or without corrections in a receptacle of
``--clearance`` at the demonstrated pose, and rolls it out on ``--n`` novel receptacle poses
(``insert_rotate_novel_target`` with the run seed = the set). ``--operator ideal`` sets the
operator's bias, noise and error rate to 0. Prints one line per set: the training episodes
(failure reason, x~) and the novel-pose successes. The README's TP-GMM probe figures come from these
calls (run by hand, not committed as results).

    PYTHONPATH=. python experiments/corrections_tp_probe.py --clearance 0.0005 --sets 0 1 --operator ideal
"""

from __future__ import annotations

import argparse

import torch

from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.method import Budget
from lfd_torch.eval.rollout import run_episode
from lfd_torch.policies.corrections_tp import CorrectionTPGMMPolicy
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.tasks.insert_rotate import InsertRotateEnv

IDEAL = {"bias": 0.0, "noise_position": 0.0, "noise_yaw_deg": 0.0, "noise_joint": 0.0, "error_rate": 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--clearance", type=float, default=0.0005, help="receptacle clearance of the roll-outs [m]"
    )
    ap.add_argument("--demo-clearance", type=float, default=0.002, help="clearance of the demonstrations [m]")
    ap.add_argument("--sets", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--strategy", choices=("correction", "none"), default="correction")
    ap.add_argument("--operator", choices=("default", "ideal"), default="default")
    ap.add_argument("--sigma-x-form", choices=("std", "variance"), default="std")
    ap.add_argument("--n", type=int, default=20, help="novel receptacle poses per set")
    a = ap.parse_args()
    torch.set_num_threads(1)
    for s in a.sets:
        demos = record_demonstrations(
            "insert_rotate",
            5,
            seed=s * 1000,
            fps=50.0,
            progress=False,
            task_kwargs={"clearance": a.demo_clearance},
        )
        kw = {"strategy": a.strategy, "sigma_x_form": a.sigma_x_form}
        if a.operator == "ideal":
            kw["operator"] = IDEAL
        pol = CorrectionTPGMMPolicy(**kw)
        recs = pol.learn(lambda: InsertRotateEnv(clearance=a.clearance, action_mode="pose"), demos, Budget())
        env = InsertRotateEnv(clearance=a.clearance, action_mode="pose")
        specs = make_episode_specs("insert_rotate_novel_target", env=env, run_seed=s, n_episodes=a.n)
        ok = sum(
            run_episode(env, pol, sp, seed=s, stage="eval", settle_time=0.5).record.success for sp in specs
        )
        env.close()
        train = [(r.failure_reason, round(r.metrics["collision_x"], 2)) for r in recs]
        print(
            f"set {s} {a.strategy} operator={a.operator}: train {train}; novel poses {ok}/{len(specs)}",
            flush=True,
        )


if __name__ == "__main__":
    main()
