"""The one method interface (issue 11): the runner drives any Method, the env follows its requirements."""

from __future__ import annotations

import numpy as np
import pytest
from delta_method import DeltaDown
from omegaconf import OmegaConf
from replay_policy import ReplayPolicy

from lfd_torch.eval.conditions import EpisodeSpec
from lfd_torch.eval.config import ExperimentConfig, MethodConfig
from lfd_torch.eval.method import Budget, EnvRequirements, Method
from lfd_torch.eval.pipeline import make_env
from lfd_torch.eval.rollout import run_episode
from lfd_torch.policies import POSE_ACTION, make_policy


def _cfg(**env):
    cfg = OmegaConf.structured(ExperimentConfig(method=MethodConfig(name="m")))
    for k, v in env.items():
        OmegaConf.update(cfg, f"env.{k}", v, force_add=True)
    return cfg


def test_method_needs_only_reset_and_act():
    with pytest.raises(TypeError, match="abstract"):
        Method()  # type: ignore[abstract]

    class Still(Method):
        def reset(self, context):
            pass

        def act(self, observation):
            return np.zeros(6)

    m = Still()
    assert m.env_requirements() == EnvRequirements() and m.learn(lambda: None, None, Budget()) == []
    assert (m.done, m.stop_reason, m.diagnostics(), m.episode_metrics()) == (False, None, {}, {})


def test_budget_rejects_negative_limits():
    with pytest.raises(ValueError, match="episodes"):
        Budget(episodes=-1)
    assert Budget(episodes=3, wall_s=1.5).env_steps is None


def test_env_is_built_from_the_methods_requirements():
    env = make_env(_cfg(), DeltaDown().env_requirements())
    try:
        assert env.cfg.action_mode == "delta" and env.action_space.shape == (6,)
    finally:
        env.close()
    env = make_env(_cfg(), make_policy("two_phase").env_requirements())
    try:
        assert make_policy("tpgmm_k8").env_requirements() == POSE_ACTION
        assert env.cfg.action_mode == "pose" and env.action_space.shape == (14,)
    finally:
        env.close()
    with pytest.raises(ValueError, match="action_mode='pose'.*'delta'"):
        make_env(_cfg(task_kwargs={"action_mode": "delta"}), POSE_ACTION)


def test_runner_calls_every_hook_of_a_non_lfd_method():
    env = make_env(_cfg(), DeltaDown().env_requirements())
    try:
        m = DeltaDown(n_steps=10)
        spec = EpisodeSpec("novel_initial", 3, 1234, {}, {"note": "x"})
        tr = run_episode(env, m, spec, seed=5, settle_time=0.1)
    finally:
        env.close()
    r = tr.record
    settle = int(round(0.1 / env.dt))
    # 10 acting steps; the settle time counts from the step of the action that said done (the 10th),
    # which is held; observe after every step
    n = 10 - 1 + settle
    assert m.calls == {"reset": 1, "act": 10, "observe": n, "end_episode": 1}
    assert r.n_steps == n and m.records == [r]
    ctx = m.contexts[0]
    assert (ctx.condition, ctx.episode, ctx.seed, ctx.stage) == ("novel_initial", 3, 5, "eval")
    assert ctx.observation.step == 0 and ctx.observation.obs.shape == env.observation_space.shape
    ts = m.transitions
    assert [t.observation.step for t in ts] == list(range(r.n_steps))
    assert all(t.next_observation.step == t.observation.step + 1 for t in ts)
    assert ts[5].next_observation is ts[6].observation
    assert ts[3].observation.time_s == pytest.approx(3 * env.dt)
    assert r.episode_return == pytest.approx(sum(t.reward for t in ts))
    assert r.metrics == {"commanded_steps": 10.0} and r.extras["diagnostics_max"] == {"k": 10.0}
    assert r.extras["note"] == "x" and r.extras["method_done"] and r.method == "delta_down"
    # the held action is the last delta: n steps down at 0.2 of the delta scale; the path measures it
    drop = float(ts[0].observation.obs[2] - ts[-1].next_observation.obs[2])
    assert drop == pytest.approx(n * 0.2 * env.delta_scale[0], rel=0.2)
    assert drop <= r.executed_path_length < 3 * drop
    assert not r.success and r.failure_reason == "not_seated"
    assert tr.executed.shape[1] == 3 and tr.data == {}


def test_lfd_policy_learns_by_fitting_and_needs_demonstrations(pcb_demos):
    pol = ReplayPolicy()
    assert pol.learn(lambda: None, pcb_demos, Budget()) == [] and hasattr(pol, "pos")
    with pytest.raises(ValueError, match="demonstrations"):
        ReplayPolicy().learn(lambda: None, None, Budget())
