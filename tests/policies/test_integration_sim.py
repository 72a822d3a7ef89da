"""Short closed-loop rollouts of the policies in the PCB env with the Cartesian impedance controller.

The env's ``"pose"`` action is ``[p, q, w_ff, phase]`` where ``phase`` blends the seed 000 gains
(0 = approaching 6000 N/m, 1 = assembling 3000 N/m), so ``k_pos`` maps to
``phase = (6000 - k_pos) / 3000`` (:func:`lfd_torch.policies.command_to_action`). Observations:
measured EE pose and the env step's mean contact
wrench (``info["wrench_mean"]``). After the plan is done the last target is held for up to 2 s.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.policies import EpisodeFrames, ImpedanceObservation, Policy, command_to_action


def rollout(policy: Policy, env, demo, hold_s: float = 2.0) -> dict:  # type: ignore[no-untyped-def]
    ip = demo.initial_pose
    obs, info = env.reset(seed=0, options={"initial_pose": (ip.position.numpy(), ip.quaternion.numpy())})
    plan = policy.plan(EpisodeFrames(demo.initial_pose, demo.goal_pose))
    policy.start(plan)
    w = np.zeros(6)
    held, steps, t_policy = 0, 0, 0.0
    rate = env.cfg.policy_rate
    while True:
        o = ImpedanceObservation(
            float(info["time"]), torch.as_tensor(obs[:3]), torch.as_tensor(obs[3:7]), torch.as_tensor(w)
        )
        t0 = time.perf_counter()
        cmd = policy.command(o)
        t_policy += time.perf_counter() - t0
        if cmd.stop_reason:
            break
        if cmd.done:
            held += 1
            if held > hold_s * rate:
                break
        obs, _, term, trunc, info = env.step(command_to_action(cmd))
        steps += 1
        w = np.asarray(info["wrench_mean"])
        if term or trunc:
            break
    return {"info": info, "cmd": cmd, "plan": plan, "act_ms": 1e3 * t_policy / max(steps, 1), "steps": steps}


@pytest.fixture(scope="module")
def env():  # type: ignore[no-untyped-def]
    from lfd_torch.sim.tasks.base import TaskConfig
    from lfd_torch.sim.tasks.pcb_insertion import PCBInsertionEnv

    e = PCBInsertionEnv(
        config=TaskConfig(policy_rate=50.0, max_episode_time=20.0, action_mode="pose", force_limit=60.0)
    )
    yield e
    e.close()


def test_two_phase_rollout_seats_the_board(two_phase, pcb_demos: DemonstrationSet, env) -> None:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    for i in (0, 2):
        out = rollout(two_phase, env, pcb_demos[i])
        info, cmd = out["info"], out["cmd"]
        assert cmd.stop_reason is None
        assert info["success"], (i, info["failure_reason"], info["insertion_depth"])
        assert info["max_force"] < 30.0
        assert out["act_ms"] < 5.0  # policy queries do not dominate a 20 ms env step
    assert time.perf_counter() - t0 < 20.0
