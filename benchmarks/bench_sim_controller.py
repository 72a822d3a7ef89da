"""Physics steps per second with the project's controllers in the 1 kHz loop vs raw ``mj_step``.

Same scene and state for every variant; one thread; target ratio >= 0.3. Scenes:

* ``free``    -- the Panda + held peg in free space (no contacts: the cheapest ``mj_step``),
* ``contact`` -- the peg pressed (25 N) into a 4-box hole with the stiff contact parameters of
  shared DESIGN.md (solref 0.004, elliptic cone, impratio 10): the situation of the assembly tasks.

Variants: raw ``mj_step`` (constant ``ctrl``), Cartesian impedance (seed 000 eq. 10, with null space;
``impedance_np10`` refreshes the null-space projector every 10 steps), admittance (seed 003, 125 Hz
outer loop), joint impedance; each as ``mj_step1 -> ctrl -> mj_step2``.
Also the scaling of independent rollouts over 1 and 2 processes (wall clock).

Timing uses the process CPU time (``time.process_time``); the raw baseline and every controller
are measured back to back in each of several rounds and the median ratio is reported, so that load
from other jobs on shared cores affects both sides of each ratio alike.

Run: ``.venv/bin/python benchmarks/bench_sim_controller.py [--steps 10000 --rounds 7]``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import time

import mujoco
import numpy as np

from lfd_torch.sim.controllers import (
    AdmittanceController,
    CartesianImpedanceController,
    JointImpedanceController,
)
from lfd_torch.sim.robot import load_scene, set_joint_state, solve_ik

DOWN = np.array([0.0, 1.0, 0.0, 0.0])
PEG = '<geom name="peg" type="cylinder" size="0.0075 0.02" pos="0 0 0.02" mass="0.05" class="part"/>'
STIFF = (
    '<default class="part"><geom solref="0.004 1" solimp="0.95 0.99 0.0005 0.5 2" '
    'friction="0.3 0.005 0.0001" '
    'condim="3" margin="0"/></default>'
)
# hole of radius 7.75 mm (0.25 mm clearance) from 4 boxes, top at z = 0.035
HOLE = "".join(
    f'<geom class="part" type="box" pos="{0.45 + dx} {dy} 0.0175" size="{sx} {sy} 0.0175"/>'
    for dx, dy, sx, sy in [
        (0.02775, 0.0, 0.02, 0.04775),
        (-0.02775, 0.0, 0.02, 0.04775),
        (0.0, 0.02775, 0.00775, 0.02),
        (0.0, -0.02775, 0.00775, 0.02),
    ]
)
FLOOR = '<geom name="floor" type="plane" size="2 2 0.1" class="part"/>'


def make(scene: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Model + data at the benchmark state of ``scene`` ("free" or "contact"), ``ctrl`` holding it."""
    m = load_scene(FLOOR + (HOLE if scene == "contact" else ""), PEG, default_xml=STIFF)
    d = mujoco.MjData(m)
    z = 0.035 + 0.04 - 0.01 if scene == "contact" else 0.3  # peg 10 mm into the hole
    res = solve_ik(m, np.array([0.45, 0.0, z]), DOWN)
    set_joint_state(m, d, res.q)
    c = AdmittanceController(m)
    c.reset(d)
    c.set_desired_wrench(np.array([0.0, 0.0, 25.0 if scene == "contact" else 0.0, 0.0, 0.0]))
    c.step(d, 1500)  # settle: pressed into the hole (contact) or holding in the air (free)
    return m, d


def run_once(scene: str, variant: str, steps: int) -> float:
    """Steps per second (process CPU time) of one variant from a fresh benchmark state."""
    m, d = make(scene)
    if variant == "raw":
        # contact: the settled controller's last torques, held constant, keep pressing in the hole;
        # free: at rest with the gravity torques as constant ctrl, the arm stays put (no contacts)
        if scene == "free":
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            d.ctrl[:] = d.qfrc_bias[:7]
        t = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(m, d)
    else:
        if variant.startswith("impedance"):
            c = CartesianImpedanceController(m, null_space_period=10 if variant.endswith("p10") else 1)
            c.hold_current_pose(d)
        elif variant == "admittance":
            c = AdmittanceController(m)
            c.reset(d)
            c.set_desired_wrench(np.array([0.0, 0.0, 25.0 if scene == "contact" else 0.0, 0.0, 0.0]))
        else:
            c = JointImpedanceController(m)
            c.hold_current(d)
        t = time.process_time()
        c.step(d, steps)
    dt = time.process_time() - t
    if (d.ncon == 0) != (scene == "free"):  # same contact situation for every variant
        raise RuntimeError(f"{variant} on {scene}: {d.ncon} contacts at the end, the scene state changed")
    if not np.all(np.isfinite(d.qpos)):
        raise RuntimeError(f"{variant} on {scene}: simulation diverged")
    return steps / dt


VARIANTS = ("impedance", "impedance_np10", "admittance", "joint")


def bench(scene: str, steps: int, rounds: int) -> dict[str, tuple[float, float]]:
    """Per variant: (median steps/s, median ratio to raw) over ``rounds`` rounds; within a round the
    raw baseline and every controller are measured back to back, so load changes hit both sides."""
    rates: dict[str, list[float]] = {v: [] for v in ("raw", *VARIANTS)}
    ratios: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for _ in range(rounds):
        raw = run_once(scene, "raw", steps)
        rates["raw"].append(raw)
        for v in VARIANTS:
            r = run_once(scene, v, steps)
            rates[v].append(r)
            ratios[v].append(r / raw)
    out = {"raw": (float(np.median(rates["raw"])), 1.0)}
    for v in VARIANTS:
        out[v] = (float(np.median(rates[v])), float(np.median(ratios[v])))
    return out


def _worker(args: tuple[str, int]) -> float:
    scene, steps = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    m, d = make(scene)
    c = CartesianImpedanceController(m)
    c.hold_current_pose(d)
    t = time.perf_counter()
    c.step(d, steps)
    return time.perf_counter() - t


def scaling(scene: str, steps: int, procs: int) -> float:
    """Aggregate impedance-controlled steps/s of ``procs`` independent rollouts in ``procs`` processes."""
    with mp.get_context("spawn").Pool(procs) as pool:
        pool.map(_worker, [(scene, 200)] * procs)  # warm-up (imports)
        t = time.perf_counter()
        pool.map(_worker, [(scene, steps)] * procs)
        return procs * steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10000, help="physics steps per measurement")
    ap.add_argument("--rounds", type=int, default=7, help="paired rounds (median reported)")
    args = ap.parse_args()
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"mujoco {mujoco.__version__}, "
        f"{args.rounds} rounds x {args.steps} steps"
    )
    print("| scene | raw mj_step [steps/s] | variant | with controller [steps/s] | ratio (median) |")
    print("|---|---|---|---|---|")
    for scene in ("free", "contact"):
        res = bench(scene, args.steps, args.rounds)
        for v in VARIANTS:
            print(f"| {scene} | {res['raw'][0]:,.0f} | {v} | {res[v][0]:,.0f} | {res[v][1]:.2f} |")
    one = scaling("contact", args.steps, 1)
    two = scaling("contact", args.steps, 2)
    print(
        f"\nimpedance rollouts, contact scene (wall clock): 1 process {one:,.0f} steps/s, "
        f"2 processes {two:,.0f} steps/s (x{two / one:.2f})"
    )


if __name__ == "__main__":
    main()
