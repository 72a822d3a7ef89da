"""Scripted human-like demonstrators and ``record_demonstrations``."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.sim import record_demonstrations
from lfd_torch.sim.demonstrators import PHASE_NAMES, ScriptedDemonstrator

TASKS = ("pcb_insertion", "peg_in_hole", "snap_fit")


@pytest.fixture(scope="session")
def demo_sets() -> dict[str, DemonstrationSet]:
    return {t: record_demonstrations(t, 3, seed=10, progress=False) for t in TASKS}


@pytest.mark.parametrize("task", TASKS)
def test_record_demonstrations_returns_a_set_with_all_fields(demo_sets, task):
    ds = demo_sets[task]
    assert isinstance(ds, DemonstrationSet) and len(ds) == 3
    assert ds.fps == 100 and ds.robot_type == "panda"
    ds.check_timing()
    for d in ds:
        assert d.success is True
        assert d.phase_names == PHASE_NAMES
        for name in (
            "joint_positions",
            "joint_velocities",
            "joint_torques",
            "ee_position",
            "ee_quaternion",
            "wrench",
            "action",
            "phase",
        ):
            assert getattr(d, name) is not None
        assert d.joint_positions.shape[1] == 7 and d.action.shape[1] == 14
        torch.testing.assert_close(
            d.timestamps[1] - d.timestamps[0], torch.tensor(0.01, dtype=d.timestamps.dtype)
        )
        # one switch from approaching (0) to assembling (1), never back
        ph = d.phase.numpy()
        assert ph[0] == 0 and ph[-1] == 1 and np.all(np.diff(ph) >= 0)
        # frames: initial = first sample, switch = measured EE pose at the switch, goal = the env's goal
        sw = int(np.argmax(ph > 0))
        torch.testing.assert_close(d.initial_pose.position, d.ee_position[0])
        torch.testing.assert_close(d.switch_pose.position, d.ee_position[sw])
        # ends at the goal
        assert torch.linalg.norm(d.ee_position[-1] - d.goal_pose.position) < 3e-3


@pytest.mark.parametrize("task", TASKS)
def test_demonstrations_look_human(demo_sets, task):
    ds = demo_sets[task]
    switch = []
    for d in ds:
        p = d.ee_position.numpy()
        ph = d.phase.numpy()
        sw = int(np.argmax(ph > 0))
        v = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.01
        va = v[: sw - 1]
        # non-constant speed with a hesitation: a pronounced local minimum inside the approach
        assert va.std() / va.mean() > 0.4
        mid = va[len(va) // 5 : 4 * len(va) // 5]
        assert mid.min() < 0.5 * mid.max()
        # overshoot / re-alignment: the distance to the switch pose is not monotone before the switch
        dist = np.linalg.norm(p[:sw] - p[sw], axis=1)
        assert np.any(np.diff(dist[sw // 2 :]) > 1e-5)
        # no pause marks the switch: still moving there
        assert v[max(sw - 3, 0) : sw + 3].max() > 2e-3
        switch.append(p[sw])
    switch = np.array(switch)
    # the measured pre-assembly (switch) poses scatter (human-like), a few mm at most
    spread = np.linalg.norm(switch - switch.mean(0), axis=1)
    assert spread.max() > 2e-4 and spread.max() < 8e-3


@pytest.mark.parametrize("task", TASKS)
def test_assembling_phase_is_replayed_for_a_clean_wrench(demo_sets, task):
    for d in demo_sets[task]:
        ph = d.phase.numpy()
        sw = int(np.argmax(ph > 0))
        teach = d.extras["wrench_teaching"].numpy()
        w = d.wrench.numpy()
        # identical before the switch (the same pass), different after (the hand is gone)
        np.testing.assert_allclose(w[:sw], teach[:sw])
        n = min(len(w), len(teach))
        assert np.abs(w[sw:n] - teach[sw:n]).max() > 0.5


def test_gains_switch_with_the_phase(demo_sets):
    d = demo_sets["pcb_insertion"][0]
    a = d.action.numpy()
    np.testing.assert_array_equal(a[:, 13], d.phase.numpy().astype(float))


def test_same_seed_same_demonstration():
    demo = ScriptedDemonstrator("peg_in_hole")
    r1 = demo.demonstrate(5)
    r2 = demo.demonstrate(5)
    np.testing.assert_allclose(r1["ee_position"], r2["ee_position"])
    r3 = demo.demonstrate(6)
    assert not np.allclose(r1["ee_position"][:50], r3["ee_position"][:50])


def test_unknown_task_raises():
    with pytest.raises(ValueError):
        record_demonstrations("screwing", 1, 0)


def test_progress_bar(capsys):
    record_demonstrations("snap_fit", 1, seed=0, progress=True)
    assert "demos snap_fit" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_twenty_demos_in_under_a_minute(task):
    t0 = time.process_time()
    ds = record_demonstrations(task, 20, seed=0, progress=False)
    cpu = time.process_time() - t0
    assert len(ds) == 20 and cpu < 60.0
    assert sum(bool(d.success) for d in ds) >= 18


def test_hold_after_success_records_the_final_press():
    short = record_demonstrations("pcb_insertion", 1, seed=3, progress=False)[0]
    held = record_demonstrations("pcb_insertion", 1, seed=3, progress=False, hold_after_success=True)[0]
    assert short.success and held.success
    assert len(held) > len(short)
    # pressing onto the standoffs: the environment pushes back up on the board
    assert float(held.wrench[-20:, 2].mean()) > 2.0
