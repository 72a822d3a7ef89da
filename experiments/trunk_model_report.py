"""Measurements of the trunk model (README: Continuum trunk robot): constant-curvature comparison on
random actuations, compliance, posture hold after kinesthetic teaching, Jacobian accuracy.

    python experiments/trunk_model_report.py --n 50 --out results/trunk_model/report.json
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from lfd_torch.geometry.quat_np import rotation_error
from lfd_torch.sim.trunk.env import NOMINAL_START, TrunkReachEnv, cc_lengths
from lfd_torch.sim.trunk.model import TrunkSpec, constant_curvature_fk
from lfd_torch.sim.trunk.teacher import measure_compliance, posture_hold


def cc_errors(n: int, seed: int, gravity: float, lo: float = 0.14, hi: float = 0.26) -> dict[str, float]:
    """Tip pose of the settled chain vs the CC kinematics of its *measured* chamber lengths, for ``n``
    actuations uniform in [lo, hi] per chamber."""
    spec = replace(TrunkSpec(), gravity=gravity)
    env = TrunkReachEnv(spec=spec, randomize_goal=False)
    rng = np.random.default_rng(seed)
    pe, oe, pe_cmd = [], [], []
    for _ in range(n):
        u = rng.uniform(lo, hi, 9)
        p, q = env.settle(u, 3.0)
        pc, qc = constant_curvature_fk(env.chamber_lengths(), spec)
        pu, _ = constant_curvature_fk(u, spec)
        pe.append(np.linalg.norm(p - pc))
        oe.append(np.degrees(np.linalg.norm(rotation_error(qc, q))))
        pe_cmd.append(np.linalg.norm(p - pu))
    pe, oe, pe_cmd = map(np.asarray, (pe, oe, pe_cmd))
    return {
        "n": n,
        "gravity": gravity,
        "position_error_mean_m": float(pe.mean()),
        "position_error_max_m": float(pe.max()),
        "orientation_error_mean_deg": float(oe.mean()),
        "orientation_error_max_deg": float(oe.max()),
        "position_error_vs_commanded_mean_m": float(pe_cmd.mean()),
    }


def jacobian_error(env: TrunkReachEnv, u: np.ndarray, h: float = 2e-3) -> float:
    """Relative Frobenius error of the implicit-function Jacobian against settled finite differences."""
    env.settle(u)
    J = env.pose_jacobian()
    p0, q0 = env.equilibrium_pose(u)
    Jfd = np.zeros((6, 9))
    for i in range(9):
        v = u.copy()
        v[i] += h
        p, q = env.equilibrium_pose(v)
        Jfd[:3, i] = (p - p0) / h
        Jfd[3:, i] = rotation_error(q, q0) / h
    return float(np.linalg.norm(J - Jfd) / np.linalg.norm(Jfd))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    u_start = cc_lengths(NOMINAL_START)
    env = TrunkReachEnv(randomize_goal=False)
    rep = {
        "cc_gravity": cc_errors(a.n, a.seed, 9.81),
        "cc_no_gravity": cc_errors(a.n, a.seed, 0.0),
        "compliance_straight": measure_compliance(env, env.trunk_spec.rest_lengths),
        "compliance_nominal_start": measure_compliance(env, u_start),
        "jacobian_rel_error_nominal_start": jacobian_error(env, u_start),
        "jacobian_rel_error_straight": jacobian_error(env, env.trunk_spec.rest_lengths + 1e-3),
        "posture_hold_compliance_on_2N": posture_hold(
            TrunkReachEnv(randomize_goal=False, action_mode="lengths", compliance=True), u_start, [2.0, 0, 0]
        ),
        "posture_hold_compliance_off_2N": posture_hold(
            TrunkReachEnv(randomize_goal=False, action_mode="lengths"), u_start, [2.0, 0, 0]
        ),
    }
    text = json.dumps(rep, indent=2)
    print(text)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
