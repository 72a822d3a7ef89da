"""Torque parity (issue 12): from states recorded in real episodes, today's controllers give the
torques (and the admittance reference, and the task monitor the unexpected-contact set) that the
control code before the speed work gave, to 1e-10 N m per physics step.

The reference was recorded at commit 27830a0 by ``tests/sim/parity/make_torque_parity.py`` (every
env and action mode, holding and random actions, scripted demonstrations through contact, the
robot-free carrier); each sample is the MuJoCo integration state before ``mj_step1``, the F/T
sensor reading the controller averages, and the controller's targets and internal state.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

from lfd_torch.sim.controllers import ImpedanceGains

PARITY_DIR = Path(__file__).resolve().parent / "parity"
_spec = importlib.util.spec_from_file_location("make_torque_parity", PARITY_DIR / "make_torque_parity.py")
mtp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mtp)

TOL = 1e-10
REF = np.load(PARITY_DIR / "torque_parity.npz")
CASE_NAMES = [c[0] for c in mtp.CASES]


def _env(task: str, kwargs: dict, kind: str):
    if kind == "demo":
        from lfd_torch.sim.demonstrators import make_demo_env

        return make_demo_env(task)
    return mtp.make_env(task, kwargs)


def _restore_panda(env, row: dict[str, np.ndarray]):
    """Put the recorded controller state into the env's Panda driver; returns the active controller."""
    drv = env.driver
    mode = ("cartesian", "joint", "admittance")[int(row["mode"][0])]
    c = drv.controller
    c.set_gains((row["K"].reshape(6, 6), row["D"].reshape(6, 6)))
    c.set_target(row["pos_d"], row["quat_d"], row["wrench_ff"])
    c.q_null = row["q_null"].copy()
    if not np.isnan(row["jq_d"][0]):
        drv.joint_controller.set_target(row["jq_d"])
    if mode == "cartesian":
        drv.active, drv.mode = c, "cartesian"
    elif mode == "joint":
        drv.active, drv.mode = drv.joint_controller, "joint"
    else:
        rot = row["a_rot"].reshape(3, 3)
        drv.set_desired_wrench(row["a_desired"][:5], rot)
        a = drv.admittance
        a.desired[:] = row["a_desired"]
        a._vel[:] = row["a_vel"]
        a._disp[:] = row["a_disp"]
        a._pos0[:] = row["a_pos0"]
        a._quat0[:] = row["a_quat0"]
        a._count = int(row["a_count"][0])
        a._acc[:] = row["a_acc"]
        a._nacc = int(row["a_nacc"][0])
        a.inner.set_target(row["a_pos_d"], row["a_quat_d"])
        # set_target normalises: the recorded command is unit to rounding, keep its exact bits
        a.inner.quat_d[:] = row["a_quat_d"]
    return drv.active


def _rows(name: str) -> list[dict[str, np.ndarray]]:
    keys = [k.split("/", 1)[1] for k in REF.files if k.startswith(name + "/")]
    cols = {k: REF[f"{name}/{k}"] for k in keys}
    n = next(iter(cols.values())).shape[0]
    rows = []
    for i in range(n):
        r = {}
        for k, col in cols.items():
            v = col[i]
            if np.all(np.isnan(v)) and k.startswith(("a_", "ref_")):
                continue
            r[k] = v
        rows.append(r)
    return rows


@pytest.mark.parametrize("name", CASE_NAMES)
def test_torques_match_recorded_reference(name: str) -> None:
    _, task, kwargs, kind = next(c for c in mtp.CASES if c[0] == name)
    env = _env(task, kwargs, kind)
    env.reset(seed=0)
    m, d, drv = env.model, env.data, env.driver
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    floating = not hasattr(drv, "controller")
    worst_tau, worst_ref, n_contact, n_adm = 0.0, 0.0, 0, 0
    for i, row in enumerate(_rows(name)):
        env.set_goal(row["fixture_pos"], 0.0)
        m.body_quat[env._fixture] = row["fixture_quat"]
        mujoco.mj_forward(m, d)
        env.fixture_rot = np.reshape(d.xmat[env._fixture], (3, 3)).copy()
        nstate = mujoco.mj_stateSize(m, spec)
        mujoco.mj_setState(m, d, row["state"][:nstate], spec)
        d.sensordata[:] = row["sensordata"][: m.nsensordata]
        if floating:
            drv.set_target(row["pos_d"], row["quat_d"], row["wrench_ff"])
            drv.set_gains(ImpedanceGains(*row["gains"]))
            d.site_xpos[:] = row["site_xpos"].reshape(-1, 3)
            d.site_xmat[:] = row["site_xmat"].reshape(-1, 9)
            d.xmat[:] = row["xmat"].reshape(-1, 9)
            d.xipos[:] = row["xipos"].reshape(-1, 3)
            d.qvel[:] = row["qvel"][: m.nv]
            drv._apply()
            err = float(np.abs(d.xfrc_applied[drv.body] - row["xfrc"]).max())
            assert err <= TOL, f"{name} sample {i}: carrier wrench differs by {err:.3g}"
            worst_tau = max(worst_tau, err)
            continue
        ctrl = _restore_panda(env, row)
        mujoco.mj_step1(m, d)
        tau = np.asarray(ctrl(d), float)
        err = float(np.abs(tau - row["tau"]).max())
        assert err <= TOL, f"{name} sample {i}: torques differ by {err:.3g} N m ({tau} vs {row['tau']})"
        assert np.abs(d.ctrl[:7] - row["ctrl"][:7]).max() <= TOL
        worst_tau = max(worst_tau, err)
        if "ref_pos" in row:
            n_adm += 1
            a = drv.admittance
            e = max(
                float(np.abs(a.inner.pos_d - row["ref_pos"]).max()),
                float(np.abs(a.inner.quat_d - row["ref_quat"]).max()),
            )
            assert e <= TOL, f"{name} sample {i}: admittance reference differs by {e:.3g}"
            worst_ref = max(worst_ref, e)
        ncon = int(row["contacts"][0])
        assert d.ncon == ncon, f"{name} sample {i}: {d.ncon} contacts, recorded {ncon}"
        want = [int(x) for x in row["contacts"][1:] if x >= 0]
        assert env.monitor.unexpected_contacts() == want, f"{name} sample {i}: unexpected contacts differ"
        n_contact += ncon > 0
    if kind == "demo" or "force" in name:
        assert n_contact > 0, f"{name}: no contact state was recorded"
    if "force" in name:
        assert n_adm > 0
