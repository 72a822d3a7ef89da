"""Seed 002 Fig. 23: the full assembly -- vision approach -> contact -> pose adjustment -> latched.

Each trial moves the base by up to +-30 mm (x, y), scatters ``--distractors`` clutter discs, starts
the robot 20 cm above and away from the base, localises the base in the ``table_cam`` image,
reaches above it, descends to the contact switch and runs the pose adjustment: a trained DDPG
(``--checkpoint`` of :class:`lfd_torch.rl.ddpg.DDPGAgent`, with ``--seed`` its run seed) or the
scripted resolved-rate reference (:func:`lfd_torch.sim.tasks.snap_fit.resolved_rate_action`).
``--method ddpg_demo`` loads a :class:`lfd_torch.rl.ddpg_demo.DDPGDemoAgent` checkpoint (DDPG from
demonstrations); the agent's config is read from the checkpoint.
Prints per-trial outcomes and the simulated / wall times of the phases (paper: 3-5 s in all).

    MUJOCO_GL=egl python experiments/full_assembly.py --trials 10 [--checkpoint runs/.../last.pt --seed 0]
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.sim.tasks.snap_fit import resolved_rate_action
from lfd_torch.vision.approach import full_assembly
from lfd_torch.vision.camera import TableCamera


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--distractors", type=int, default=4)
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--seed", type=int, default=0, help="the DDPG run's seed (checkpoint) / trial seed base")
    ap.add_argument("--method", choices=("ddpg", "ddpg_demo"), default="ddpg", help="the checkpoint's agent")
    ap.add_argument("--backend", default="egl")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    logging.disable(logging.WARNING)
    env = SnapFitEnv(n_distractors=a.distractors)
    if a.checkpoint is not None:
        from lfd_torch.rl.checkpoint import load_checkpoint
        from lfd_torch.rl.ddpg import DDPGAgent
        from lfd_torch.rl.ddpg_demo import DDPGDemoAgent

        saved = json.loads(load_checkpoint(a.checkpoint)["agent"]["config"])
        saved = {k: tuple(v) if isinstance(v, list) else v for k, v in saved.items()}
        cls = DDPGDemoAgent if a.method == "ddpg_demo" else DDPGAgent
        agent = cls({**saved, "progress": False, "log_dir": None, "checkpoint_dir": None}, seed=a.seed)
        agent.load_checkpoint(a.checkpoint, env=SnapFitEnv())

        def act(obs: np.ndarray) -> np.ndarray:
            return agent.act_on(env, obs)

        policy = a.method
    else:

        def act(obs: np.ndarray) -> np.ndarray:
            return resolved_rate_action(env, 0.002)

        policy = "resolved_rate"
    rng = np.random.default_rng(a.seed)
    cam = TableCamera(env, backend=a.backend)
    rows = []
    try:
        for i in range(a.trials):
            off = rng.uniform(-0.03, 0.03, size=2)
            b = env._fixture_pos0 + np.array([off[0], off[1], 0.0])
            start = b + np.array([-0.08, 0.1 * np.sign(rng.uniform(-1, 1)), 0.2])
            r = full_assembly(env, cam, act, seed=10_000 + i, base_position=b, start_position=start)
            rows.append({
                "trial": i, "success": r["success"], "failure_reason": r["failure_reason"],
                "steps": r["steps"],
                "localisation_error_mm": float(np.linalg.norm(r["error"]) * 1e3),
                "localise_ms": 1e3 * r["localize_s"], "approach_sim_s": r.get("sim_time", float("nan")),
                "adjust_sim_s": r.get("adjust_sim_time", float("nan")), "total_sim_s": r["total_sim_time"],
                "total_wall_s": r["total_wall_time"],
            })  # fmt: skip
            print(rows[-1])
    finally:
        cam.close()
    ok = [x for x in rows if x["success"]]
    summary = {
        "policy": policy,
        "trials": len(rows),
        "successes": len(ok),
        "total_sim_s_of_successes": [
            float(np.min([x["total_sim_s"] for x in ok])),
            float(np.max([x["total_sim_s"] for x in ok])),
        ]
        if ok
        else None,
        "rows": rows,
    }
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}))
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
