"""Seed 002 sec. III-A measured: base localisation error against the simulator's ground truth.

For each scene the snap-fit's base is moved uniformly by +-30 mm in x and y (the env's goal range,
yaw 0) and the world-fixed ``table_cam`` image is localised (:mod:`lfd_torch.vision`). Three
settings: a clean scene, clutter (``--distractors`` red discs of the marker's radius and colour on
the table), and clutter with a noisy camera (pixel noise, blur, darker lighting). Prints a table
and writes JSON (errors [mm], time per localisation [ms], Hough calls, how often the strongest
circle of the first call was the wrong one).

    MUJOCO_GL=egl python experiments/vision_localisation.py --n 100 --out results/vision/localisation.json
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.vision.camera import TableCamera
from lfd_torch.vision.localize import CameraNoise

SETTINGS = {
    "clean": (0, None),
    "clutter": (None, None),
    "clutter_noisy": (None, CameraNoise(pixel_sigma=12.0, blur_sigma=1.5, gain=0.7, offset=-10.0)),
}


def measure(n: int, n_distractors: int, noise: CameraNoise | None, seed: int, backend: str = "egl") -> dict:
    """Localise ``n`` randomised scenes; returns per-scene errors and summary numbers."""
    env = SnapFitEnv(n_distractors=n_distractors, start_mode="above")
    rng = np.random.default_rng(seed)
    cam = TableCamera(env, backend=backend, noise=noise, seed=seed)
    loc = cam.localizer()
    errs, secs, calls, first_wrong, missed = [], [], [], 0, 0
    try:
        for i in range(n):
            off = rng.uniform(-0.03, 0.03, size=2)
            b = env._fixture_pos0 + np.array([off[0], off[1], 0.0])
            env.reset(seed=seed * 100_000 + i, options={"goal": (tuple(b), 0.0)})
            res = loc.locate(cam.image())
            secs.append(res.seconds)
            calls.append(res.hough_calls)
            if not res.found:
                missed += 1
                continue
            errs.append(float(np.linalg.norm(res.position[:2] - env.fixture_pos[:2])))
            first_wrong += int(not res.first_pick_correct)
    finally:
        cam.close()
    e = np.asarray(errs) * 1e3
    return {
        "n": n,
        "n_distractors": n_distractors,
        "noise": None if noise is None else noise.__dict__,
        "found": n - missed,
        "error_mm": {
            "mean": float(e.mean()) if e.size else None,
            "p95": float(np.percentile(e, 95)) if e.size else None,
            "max": float(e.max()) if e.size else None,
        },
        "time_ms": {"mean": 1e3 * float(np.mean(secs)), "max": 1e3 * float(np.max(secs))},
        "hough_calls": {"mean": float(np.mean(calls)), "max": int(np.max(calls))},
        "first_pick_wrong": first_wrong,
        "errors_mm": [float(x) for x in e],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--distractors", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default=os.environ.get("MUJOCO_GL", "egl"))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    logging.disable(logging.WARNING)
    out = {"date": time.strftime("%Y-%m-%d"), "machine": platform.node(), "settings": {}}
    try:
        out["git"] = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
    except OSError:  # no git on this machine: the record says so
        out["git"] = None
    print(
        "| setting | scenes | found | error mean / p95 / max [mm] | time mean / max [ms] "
        "| Hough calls mean / max | strongest circle wrong |"
    )
    print("|---|---:|---:|---|---|---|---:|")
    for name, (nd, noise) in SETTINGS.items():
        r = measure(a.n, a.distractors if nd is None else nd, noise, a.seed, a.backend)
        out["settings"][name] = r
        em, t, h = r["error_mm"], r["time_ms"], r["hough_calls"]
        print(
            f"| {name} | {r['n']} | {r['found']} | {em['mean']:.3f} / {em['p95']:.3f} / {em['max']:.3f} | "
            f"{t['mean']:.1f} / {t['max']:.1f} | {h['mean']:.2f} / {h['max']} | {r['first_pick_wrong']} |"
        )
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
