"""Record the torque-parity reference: per sampled physics step of real episodes, the state the
controller saw and the torques (and admittance reference) it produced.

Made once from the control code before the speed work of issue 12 (commit 27830a0); the test
``tests/sim/test_torque_parity.py`` restores every recorded state, runs today's controller on it and
requires the same torques to 1e-10 N m (and the same admittance reference and unexpected-contact set).

Cases: every registered env in each of its action modes, with the env's holding action and with
random actions (``action_space.sample``), plus the scripted demonstration of each task (pose mode,
contact through the whole assembly phase) and the robot-free carrier. A case runs episodes until it
has ``SAMPLES`` samples, one every ``STRIDE`` physics steps (37 is prime to the admittance's 8-step
outer period, so every phase of it is sampled; demonstrations every ``DEMO_STRIDE``), and in addition
every ``CONTACT_STRIDE``-th step while there are contacts (so that contact states are well covered).

Usage (repository root): ``python tests/sim/parity/make_torque_parity.py`` writes
``tests/sim/parity/torque_parity.npz``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

OUT = Path(__file__).with_name("torque_parity.npz")
STRIDE = 37
DEMO_STRIDE = 131
CONTACT_STRIDE = 5
SAMPLES = 60
MAX_CONTACTS = 64

#: (name, env class, env kwargs, action kind): kind "hold", "random" or "demo"
CASES: list[tuple[str, str, dict[str, Any], str]] = [
    ("pcb_pose_hold", "pcb_insertion", {"action_mode": "pose"}, "hold"),
    ("pcb_pose_random", "pcb_insertion", {"action_mode": "pose"}, "random"),
    ("pcb_pose_demo", "pcb_insertion", {}, "demo"),
    ("pcb_delta_hold", "pcb_insertion", {"action_mode": "delta"}, "hold"),
    ("pcb_delta_random", "pcb_insertion", {"action_mode": "delta"}, "random"),
    ("peg_force_hold", "peg_in_hole", {"action_mode": "force"}, "hold"),
    ("peg_force_random", "peg_in_hole", {"action_mode": "force"}, "random"),
    ("peg_pose_hold", "peg_in_hole", {"action_mode": "pose"}, "hold"),
    ("peg_pose_random", "peg_in_hole", {"action_mode": "pose"}, "random"),
    ("peg_pose_demo", "peg_in_hole", {}, "demo"),
    ("peg_delta_random", "peg_in_hole", {"action_mode": "delta"}, "random"),
    ("snap_joint_hold", "snap_fit", {"action_mode": "joint_delta"}, "hold"),
    ("snap_joint_random", "snap_fit", {"action_mode": "joint_delta"}, "random"),
    ("snap_pose_hold", "snap_fit", {"action_mode": "pose"}, "hold"),
    ("snap_pose_random", "snap_fit", {"action_mode": "pose"}, "random"),
    ("snap_pose_demo", "snap_fit", {}, "demo"),
    ("snap_delta_random", "snap_fit", {"action_mode": "delta"}, "random"),
    ("pcb_floating_random", "pcb_insertion", {"action_mode": "pose", "robot": "floating"}, "random"),
    ("peg_floating_hold", "peg_in_hole", {"action_mode": "pose", "robot": "floating"}, "hold"),
]


def make_env(task: str, kwargs: dict[str, Any]):
    """The registered env class of ``task`` with its own defaults and ``kwargs`` as overrides."""
    from lfd_torch.sim.tasks import PCBInsertionEnv, PegInHoleEnv, SnapFitEnv

    cls = {"pcb_insertion": PCBInsertionEnv, "peg_in_hole": PegInHoleEnv, "snap_fit": SnapFitEnv}[task]
    return cls(**kwargs)


def holding_action(env) -> np.ndarray:
    """The env's action that keeps the current pose (pose / delta / joint_delta) or force (25 N)."""
    mode = env.cfg.action_mode
    if mode == "pose":
        p, q = env.driver.ee_pose()
        return np.concatenate([p, q, np.zeros(6), [0.0]])
    if mode == "force":
        return np.array([0.0, 0.0, 25.0, 0.0, 0.0])
    return np.zeros(env.action_space.shape)


def capture_panda(drv) -> dict[str, np.ndarray]:
    """The controller state the torques depend on (named fields, flat float arrays)."""
    c = drv.controller
    out = {
        "mode": np.array([("cartesian", "joint", "admittance").index(drv.mode)], float),
        "pos_d": c.pos_d.copy(),
        "quat_d": c.quat_d.copy(),
        "wrench_ff": c.wrench_ff.copy(),
        "K": c.stiffness.ravel(),
        "D": c.damping.ravel(),
        "q_null": c.q_null.copy(),
        "jq_d": drv.joint_controller.q_d.copy()
        if drv.joint_controller.q_d is not None
        else np.full(7, np.nan),
    }
    a = drv.admittance
    if a is not None and drv.mode == "admittance":
        out.update(
            a_desired=a.desired.copy(),
            a_vel=np.asarray(a._vel, float).copy(),
            a_disp=a._disp.copy(),
            a_pos0=a._pos0.copy(),
            a_quat0=a._quat0.copy(),
            a_count=np.array([a._count], float),
            a_acc=a._acc.copy(),
            a_nacc=np.array([a._nacc], float),
            a_pos_d=a.inner.pos_d.copy(),
            a_quat_d=a.inner.quat_d.copy(),
            a_rot=a.frame_rotation.ravel(),
        )
    return out


def capture_floating(drv) -> dict[str, np.ndarray]:
    """Inputs of the carrier's impedance wrench (it reads the kinematics of the previous mj_step)."""
    d = drv.data
    return {
        "pos_d": drv.pos_d.copy(),
        "quat_d": drv.quat_d.copy(),
        "wrench_ff": drv.wrench_ff.copy(),
        "gains": np.array([drv.gains.k_pos, drv.gains.k_ori, drv.gains.d_pos, drv.gains.d_ori]),
        "site_xpos": d.site_xpos.ravel().copy(),
        "site_xmat": d.site_xmat.ravel().copy(),
        "xmat": d.xmat.ravel().copy(),
        "xipos": d.xipos.ravel().copy(),
        "qvel": d.qvel.copy(),
    }


class Recorder:
    """Wraps ``env.driver.step`` with the same loop, sampling every ``STRIDE``-th physics step."""

    def __init__(self, env, stride: int = STRIDE) -> None:
        self.env = env
        self.stride = stride
        self.count = 0
        self.rows: list[dict[str, np.ndarray]] = []
        drv = env.driver
        self.floating = not hasattr(drv, "controller")
        self.spec = mujoco.mjtState.mjSTATE_INTEGRATION
        drv.step = self.step  # type: ignore[method-assign]

    def full(self) -> bool:
        return len(self.rows) >= SAMPLES

    def _state(self) -> np.ndarray:
        m, d = self.env.model, self.env.data
        s = np.empty(mujoco.mj_stateSize(m, self.spec))
        mujoco.mj_getState(m, d, s, self.spec)
        return s

    def _common(self) -> dict[str, np.ndarray]:
        m, d, fx = self.env.model, self.env.data, self.env._fixture
        return {
            "state": self._state(),
            "sensordata": d.sensordata.copy(),
            "fixture_pos": m.body_pos[fx].copy(),
            "fixture_quat": m.body_quat[fx].copy(),
        }

    def _contacts(self) -> np.ndarray:
        bad = self.env._unexpected_contacts()  # 27830a0: AssemblyEnv._unexpected_contacts
        out = np.full(MAX_CONTACTS + 1, -1.0)
        out[0] = self.env.data.ncon
        out[1 : 1 + len(bad)] = bad
        return out

    def step(self, n: int = 1, monitor: Any = None) -> None:
        drv = self.env.driver
        m, d = drv.model, drv.data
        for i in range(n):
            self.count += 1
            take = not self.full() and (
                self.count % self.stride == 0 or (d.ncon > 0 and self.count % CONTACT_STRIDE == 0)
            )
            if self.floating:
                if take:
                    row = {**self._common(), **capture_floating(drv)}
                drv._apply()
                if take:
                    row["xfrc"] = d.xfrc_applied[drv.body].copy()
                    self.rows.append(row)
                mujoco.mj_step(m, d)
            else:
                ctrl = drv.active
                if take:
                    row = {**self._common(), **capture_panda(drv)}
                mujoco.mj_step1(m, d)
                tau = ctrl(d)
                if take:
                    row["tau"] = np.asarray(tau, float).copy()
                    row["ctrl"] = d.ctrl.copy()
                    if drv.mode == "admittance":
                        row["ref_pos"] = drv.admittance.inner.pos_d.copy()
                        row["ref_quat"] = drv.admittance.inner.quat_d.copy()
                    row["contacts"] = self._contacts()
                    self.rows.append(row)
                mujoco.mj_step2(m, d)
            if monitor is not None and monitor(i):
                break
        if self.floating:
            mujoco.mj_kinematics(m, d)


def record_case(task: str, kwargs: dict[str, Any], kind: str, seed: int) -> list[dict[str, np.ndarray]]:
    """Run episodes of one case until it has ``SAMPLES`` samples; returns the rows."""
    if kind == "demo":
        from lfd_torch.sim.demonstrators import ScriptedDemonstrator

        demo = ScriptedDemonstrator(task)
        rec = Recorder(demo.env, DEMO_STRIDE)
        k = 0
        while not rec.full():
            demo.demonstrate(seed + k)
            k += 1
        return rec.rows
    env = make_env(task, kwargs)
    rec = Recorder(env)
    env.action_space.seed(seed)
    ep = 0
    while not rec.full():
        env.reset(seed=seed + ep)
        ep += 1
        for _ in range(env.max_policy_steps):
            a = holding_action(env) if kind == "hold" else env.action_space.sample()
            *_, term, trunc, _ = env.step(a)
            if term or trunc or rec.full():
                break
    return rec.rows


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    for k, (name, task, kwargs, kind) in enumerate(CASES):
        rows = record_case(task, kwargs, kind, 100 + 10 * k)
        keys = set().union(*(r.keys() for r in rows))
        for key in sorted(keys):
            width = max(r[key].size for r in rows if key in r)
            col = np.full((len(rows), width), np.nan)
            for i, r in enumerate(rows):
                if key in r:
                    col[i, : r[key].size] = r[key]
            arrays[f"{name}/{key}"] = col
        ncon = [int(r["contacts"][0]) for r in rows if "contacts" in r]
        print(f"{name}: {len(rows)} samples, contacts in {sum(c > 0 for c in ncon)} of them", flush=True)
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
