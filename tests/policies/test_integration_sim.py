"""Short closed-loop rollouts of the policies in the PCB env with the Cartesian impedance controller,
through the experiments' own runner (:func:`lfd_torch.eval.rollout.run_episode`: the env's ``"pose"``
action from each command, observations with the env step's mean contact wrench, the last target held
for ``settle_time`` after the plan is done).

Timing (policy queries against the 20 ms env step, wall time per episode) is measured in
``benchmarks/bench_policy_loop.py``, not asserted here.
"""

from __future__ import annotations

import pytest

from lfd_torch.data import DemonstrationSet
from lfd_torch.eval.conditions import make_episode_specs
from lfd_torch.eval.rollout import run_episode


@pytest.fixture(scope="module")
def env():  # type: ignore[no-untyped-def]
    from lfd_torch.sim.tasks.pcb_insertion import PCBInsertionEnv

    e = PCBInsertionEnv(max_episode_time=20.0)
    yield e
    e.close()


def test_two_phase_rollout_seats_the_board(two_phase, pcb_demos: DemonstrationSet, env) -> None:  # type: ignore[no-untyped-def]
    specs = make_episode_specs(
        "retrieval",
        env=env,
        demos=pcb_demos,
        run_seed=0,
        n_retrieval=3,
        n_novel_initial=0,
        n_novel_goal=0,
        goal_offset_xy=0.02,
        goal_yaw_deg=15.0,
        novel_seed=100_000,
    )
    for spec in (specs[0], specs[2]):
        rec = run_episode(env, two_phase, spec, name="two_phase", seed=0, settle_time=2.0).record
        assert rec.failure_reason == "none", (spec.episode, rec.failure_reason, rec.extras["failure_detail"])
        assert rec.success and rec.extras["seated"] and not rec.extras["collided"]
        assert rec.extras["method_done"]  # the plan ran to its end, no wrench-band stop
        assert rec.peak_force < 30.0
