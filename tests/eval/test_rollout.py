"""Rollout runner and conditions, with the test-only replay policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from replay_policy import ReplayPolicy

from lfd_torch.eval.conditions import EpisodeSpec, fixture_from_goal, make_episode_specs
from lfd_torch.eval.rollout import run_episode
from lfd_torch.policies.adapters import command_to_action
from lfd_torch.policies.base import Command


def _specs(cond, env, demos, n=3, seed=0):
    return make_episode_specs(
        cond,
        env=env,
        demos=demos,
        run_seed=seed,
        n_retrieval=None,
        n_novel_initial=n,
        n_novel_goal=n,
        goal_offset_xy=0.02,
        goal_yaw_deg=15.0,
        novel_seed=100_000,
    )


def test_command_to_action_maps_stiffness_to_gain_phase():
    cmd = Command(torch.zeros(3, dtype=torch.float64), torch.tensor([0.0, 1, 0, 0]), k_pos=6000.0)
    assert command_to_action(cmd)[13] == 0.0
    cmd.k_pos = 3000.0
    assert command_to_action(cmd)[13] == 1.0
    cmd.k_pos = 4500.0
    assert command_to_action(cmd)[13] == pytest.approx(0.5)
    cmd.k_pos = 10000.0
    with pytest.raises(ValueError, match="k_pos"):
        command_to_action(cmd)
    cmd.k_pos, cmd.gains = 3000.0, {"k_pos": 3000.0, "k_ori": 3000.0**0.5, "d_pos": 100.0, "d_ori": 10.0}
    assert command_to_action(cmd)[13] == 1.0  # the seed 000 rule: what the env applies
    cmd.gains = {"k_pos": 3000.0, "d_pos": 40.0}
    with pytest.raises(ValueError, match="d_pos"):
        command_to_action(cmd)


def test_specs_are_deterministic_and_within_the_documented_ranges(pcb_env, pcb_demos):
    a = _specs("novel_goal", pcb_env, pcb_demos, n=20)
    b = _specs("novel_goal", pcb_env, pcb_demos, n=20)
    assert a == b
    pcb_env.reset(seed=0)
    nominal = pcb_env.fixture_pos
    off = np.array([s.options["goal"][0] for s in a]) - nominal
    assert np.all(np.abs(off[:, :2]) <= 0.02) and np.allclose(off[:, 2], 0.0)
    assert np.all(np.abs(np.degrees([s.options["goal"][1] for s in a])) <= 15.0)
    assert len({s.options["goal"][1] for s in a}) == 20
    assert [s.description["fixture_yaw"] for s in a] == [s.options["goal"][1] for s in a]
    other_seed = _specs("novel_goal", pcb_env, pcb_demos, n=20, seed=1)
    assert other_seed != a
    ni = _specs("novel_initial", pcb_env, pcb_demos, n=5)
    assert all(np.allclose(s.options["goal"][0], nominal) and "initial_pose" not in s.options for s in ni)
    ret = _specs("retrieval", pcb_env, pcb_demos)
    assert len(ret) == len(pcb_demos)
    assert np.allclose(ret[0].options["initial_pose"][0], pcb_demos[0].initial_pose.position.numpy())


def test_fixture_from_goal_inverts_set_goal(pcb_env):
    pcb_env.reset(seed=0)
    pos0 = pcb_env.fixture_pos.copy()
    pcb_env.set_goal(pos0 + np.array([0.01, -0.015, 0.0]), np.radians(12.0))
    gp, gq = pcb_env.goal_pos.copy(), pcb_env.goal_quat.copy()
    pcb_env.set_goal(pos0, 0.0)
    fpos, yaw = fixture_from_goal(pcb_env, gp, gq)
    assert np.allclose(fpos, pos0 + np.array([0.01, -0.015, 0.0]), atol=1e-9)
    assert yaw == pytest.approx(np.radians(12.0))
    assert np.allclose(pcb_env.fixture_pos, pos0)  # left as it was


@pytest.mark.parametrize("condition", ["retrieval", "novel_initial", "novel_goal"])
def test_replay_rollout_succeeds_and_is_measured(pcb_env, pcb_demos, condition):
    policy = ReplayPolicy().fit(pcb_demos)
    spec = _specs(condition, pcb_env, pcb_demos, n=1)[0]
    tr = run_episode(pcb_env, policy, spec, seed=0)
    r = tr.record
    assert r.success, (r.failure_reason, r.extras)
    assert r.failure_reason == "none"
    assert r.condition == condition and r.method == "replay" and r.episode == 0 and r.stage == "eval"
    assert r.metrics["generated_path_length"] == pytest.approx(policy.last_plan.path_length)
    assert torch.equal(tr.data["generated"], policy.last_plan.positions)
    assert 0.1 < r.executed_path_length < 1.0 and 1.0 < r.duration_s < 30.0
    assert r.peak_force > 0.0
    assert r.n_steps == pytest.approx(r.duration_s / pcb_env.dt, abs=1)
    assert np.isfinite(r.episode_return) and r.episode_return != 0.0
    assert r.extras["method_done"] and r.extras["act_time_s"] >= 0.0 and r.extras["plan_points"] > 10
    # the episode started where the spec says
    if "initial_pose" in spec.options:
        assert np.allclose(r.extras["initial_position"], spec.options["initial_pose"][0])
    assert r.extras["fixture_position"] == list(spec.options["goal"][0])


def test_on_step_sees_every_env_step(pcb_env, pcb_demos):
    policy = ReplayPolicy().fit(pcb_demos)
    spec = _specs("retrieval", pcb_env, pcb_demos)[0]
    depths: list[float] = []
    r = run_episode(
        pcb_env, policy, spec, seed=0, on_step=lambda e: depths.append(e._insertion_depth())
    ).record
    assert len(depths) == r.n_steps
    assert depths[-1] == pytest.approx(r.extras["insertion_depth"])


def test_policy_stop_reason_fails_the_episode(pcb_env, pcb_demos):
    policy = ReplayPolicy(stop_at=50).fit(pcb_demos)
    spec = _specs("retrieval", pcb_env, pcb_demos)[0]
    r = run_episode(pcb_env, policy, spec, seed=0).record
    assert not r.success and r.failure_reason == "test_stop"
    assert r.duration_s == pytest.approx(0.5, abs=0.02)


def test_plan_error_is_a_failed_episode(pcb_env, pcb_demos):
    class Broken(ReplayPolicy):
        def plan(self, frames):
            raise RuntimeError("cannot plan")

    spec = EpisodeSpec("novel_initial", 0, 1, {"goal": (tuple(pcb_env.fixture_pos), 0.0)})
    r = run_episode(pcb_env, Broken().fit(pcb_demos), spec, seed=0, name="broken").record
    assert not r.success and r.failure_reason == "plan_error" and "cannot plan" in r.extras["error"]
    assert r.method == "broken" and r.n_steps == 0 and np.isnan(r.metrics["generated_path_length"])


def test_a_task_registers_its_own_condition_with_generic_reset_options(pcb_env, pcb_demos):
    """A condition registered outside the PCB code: its spec's options go to env.reset untouched."""
    from lfd_torch.eval.conditions import register_condition, registered_conditions

    def shifted_start(req):
        (dz,) = req.need("dz")
        d = req.demos[0]
        p = (d.initial_pose.position.double() + torch.tensor([0.0, 0.0, dz])).tolist()
        opts = {"initial_pose": (tuple(p), tuple(d.initial_pose.quaternion.tolist()))}
        return [EpisodeSpec("shifted_start", 0, 5, opts, {"dz": dz})]

    register_condition("shifted_start_test", shifted_start)
    assert registered_conditions()[:3] == ("retrieval", "novel_initial", "novel_goal")
    assert "shifted_start_test" in registered_conditions()
    register_condition("shifted_start_test", shifted_start)  # the same builder again: no-op
    with pytest.raises(ValueError, match="already registered"):
        register_condition("retrieval", shifted_start)
    with pytest.raises(KeyError, match="dz"):
        make_episode_specs("shifted_start_test", env=pcb_env, demos=pcb_demos, run_seed=0)
    with pytest.raises(ValueError, match="unknown condition 'nope'.*shifted_start_test"):
        make_episode_specs("nope", env=pcb_env, demos=pcb_demos, run_seed=0)
    (spec,) = make_episode_specs("shifted_start_test", env=pcb_env, demos=pcb_demos, run_seed=0, dz=0.01)
    r = run_episode(pcb_env, ReplayPolicy().fit(pcb_demos), spec, seed=0).record
    assert r.condition == "shifted_start" and r.extras["dz"] == 0.01
    assert np.allclose(r.extras["initial_position"], spec.options["initial_pose"][0])
