"""SAC on the peg-in-hole: seed 003 Table 1 defaults, SB3 parity, training records, checkpoints, resume."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import stable_baselines3
import torch
from stable_baselines3.common.monitor import Monitor

from lfd_torch.eval.method import Budget
from lfd_torch.eval.results import EpisodeRecord
from lfd_torch.rl.checkpoint import load_checkpoint
from lfd_torch.rl.episodes import EpisodeTracker
from lfd_torch.rl.sac import SAC, SACAgent, SACConfig
from lfd_torch.sim.tasks import PegInHoleEnv

_JOB = Path(__file__).parent / "sac_job.py"
_SMALL = {"gradient_steps": 4, "learning_starts": 8, "batch_size": 16, "progress": False}


@pytest.fixture(autouse=True)
def _one_thread_quiet():
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


def _short_env():
    return PegInHoleEnv(max_episode_time=3.0)  # 6 policy steps


def test_config_defaults_are_seed003_table1_and_reach_sb3():
    cfg = SACConfig()
    assert (cfg.batch_size, cfg.learning_rate, cfg.tau, cfg.buffer_size, cfg.gamma) == (
        64,
        3e-4,
        0.005,
        3000,
        0.99,
    )
    assert cfg.hidden_sizes == (32, 32) and cfg.target_entropy == -7.0 and cfg.gradient_steps == 50
    agent = SACAgent(seed=0)
    env = PegInHoleEnv()
    m = agent.build(env)
    assert m.batch_size == 64 and m.buffer_size == 3000 and m.learning_starts == 64
    assert m.train_freq.frequency == 1 and m.train_freq.unit.value == "episode" and m.gradient_steps == 50
    assert m.target_entropy == -7.0 and m.tau == 0.005 and m.gamma == 0.99
    widths = [l.out_features for l in m.actor.latent_pi if isinstance(l, torch.nn.Linear)]
    assert widths == [32, 32]
    for q in m.critic.q_networks:
        assert [l.out_features for l in q if isinstance(l, torch.nn.Linear)] == [32, 32, 1]
    assert len(m.critic.q_networks) == 2  # two critics (seed 003 sec. 4.4)
    np.testing.assert_array_equal(m.action_space.low, [-5, -5, 20, -0.5, -0.5])
    np.testing.assert_array_equal(m.action_space.high, [5, 5, 30, 0.5, 0.5])
    req = agent.env_requirements()
    assert req.action_mode == "force" and req.env_kwargs["observation_mode"] == "hole_state"
    env.close()


def test_config_rejects_unknown_and_bad_values():
    with pytest.raises(TypeError, match="unknown SACConfig option"):
        SACConfig.from_mapping({"batchsize": 3})
    with pytest.raises(ValueError, match="tau"):
        SACConfig(tau=0.0)
    base = {"batch_size": 32}
    assert SACConfig.from_mapping(base).gradient_steps == 50 and base == {"batch_size": 32}
    with pytest.raises(ValueError, match="finite budget"):
        SACAgent(seed=0).learn(_short_env, None, Budget())


def test_subclass_with_hooks_unchanged_reproduces_plain_sb3_sac():
    kwargs = SACConfig.from_mapping(_SMALL).sb3_kwargs()
    weights = []
    for cls in (stable_baselines3.SAC, SAC):
        torch.manual_seed(123)  # both start from the same global state
        env = Monitor(EpisodeTracker(_short_env(), seed=5))
        model = cls("MlpPolicy", env, seed=5, **kwargs)
        model.learn(total_timesteps=40)
        assert model._n_updates > 0
        weights.append({k: v.clone() for k, v in model.policy.state_dict().items()})
        weights.append(model.log_ent_coef.detach().clone())
        env.close()
    (plain, plain_alpha, ours, ours_alpha) = weights
    assert plain.keys() == ours.keys()
    for k in plain:
        assert torch.equal(plain[k], ours[k]), k
    assert torch.equal(plain_alpha, ours_alpha)


def test_training_records_one_per_episode_and_stop_after_last_update(tmp_path):
    seen = []
    evaluated = []
    agent = SACAgent({**_SMALL, "eval_every": 2, "log_dir": str(tmp_path / "logs")}, seed=2)

    def plain_loop_evaluation(agent, n_done):
        """Evaluation in this test: a plain loop over env.step with the deterministic actor
        (the experiment runner fills this hook with its run_episode)."""
        env = _short_env()
        obs, _ = env.reset(seed=1000 + n_done)
        ret, done = 0.0, False
        while not done:
            a = agent.act(obs)
            assert env.action_space.contains(a)
            obs, r, term, trunc, _ = env.step(a)
            ret += r
            done = term or trunc
        evaluated.append((n_done, ret))
        env.close()

    agent.evaluation_hook = plain_loop_evaluation
    records = agent.learn(_short_env, None, Budget(episodes=4), callbacks=[seen.append])
    assert all(isinstance(r, EpisodeRecord) for r in records)
    assert [r.episode for r in records] == [0, 1, 2, 3] and seen == records
    assert all(r.stage == "train" and r.condition == "train" and r.method == "sac" for r in records)
    m = agent.model
    assert sum(r.n_steps for r in records) == m.num_timesteps
    # every episode after the warm-up got its 4 updates, the last one included
    steps = np.cumsum([r.n_steps for r in records])
    assert m._n_updates == 4 * int(np.sum(steps > 8))
    assert len(m.update_history["q1_loss"]) == m._n_updates
    assert [n for n, _ in evaluated] == [2, 4]
    for r in records:
        assert r.failure_reason in {"none", "timeout", "excessive_force", "left_workspace"}
        assert -1 / 60 * r.n_steps - 2 <= r.episode_return <= 2
    assert len(agent.timing) == 4 and all(t["env_s"] > 0 for t in agent.timing)
    assert (tmp_path / "logs" / "progress.csv").exists()
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "logs").iterdir())


def test_checkpoint_is_weights_only_and_round_trips(tmp_path):
    agent = SACAgent({**_SMALL, "checkpoint_dir": str(tmp_path)}, seed=4)
    agent.learn(_short_env, None, Budget(episodes=3))
    state = load_checkpoint(tmp_path / "last.pt")  # torch.load(weights_only=True)
    assert state["algorithm"]["counters"]["num_timesteps"] == agent.model.num_timesteps
    other = SACAgent({**_SMALL, "checkpoint_dir": str(tmp_path)}, seed=4)
    env = _short_env()
    other.load_checkpoint(tmp_path / "last.pt", env=env)
    for (k, a), (_, b) in zip(
        agent.model.policy.state_dict().items(), other.model.policy.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), k
    rb_a, rb_b = agent.model.replay_buffer, other.model.replay_buffer
    assert rb_a.pos == rb_b.pos and np.array_equal(rb_a.observations, rb_b.observations)
    assert np.array_equal(rb_a.actions, rb_b.actions) and np.array_equal(rb_a.rewards, rb_b.rewards)
    assert all(isinstance(r, EpisodeRecord) for r in other.records)
    assert [r.as_dict() for r in other.records] == [r.as_dict() for r in agent.records]
    # the checkpoint holds them in their serialised form
    assert json.loads(state["agent"]["records"]) == [r.as_dict() for r in agent.records]
    assert other.model.update_history == agent.model.update_history
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(agent.act(obs), other.act(obs))
    with pytest.raises(ValueError, match="seed"):
        SACAgent(_SMALL, seed=5).load_checkpoint(tmp_path / "last.pt", env=env)
    with pytest.raises(ValueError, match="hyper-parameters"):
        SACAgent({**_SMALL, "gamma": 0.9}, seed=4).load_checkpoint(tmp_path / "last.pt", env=env)
    env.close()


def _run_job(out: Path, ckpt: Path, episodes: int) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.Popen(
        [sys.executable, str(_JOB), str(out), str(ckpt), str(episodes)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_killed_run_resumes_to_the_records_and_weights_of_an_uninterrupted_run(tmp_path):
    episodes = 5
    full = _run_job(tmp_path / "full", tmp_path / "full_ckpt", episodes)
    # the run to interrupt: SIGKILL once its checkpoint holds 2 finished episodes
    job = _run_job(tmp_path / "killed", tmp_path / "killed_ckpt", episodes)
    ck = tmp_path / "killed_ckpt" / "last.pt"
    deadline = time.monotonic() + 300
    n_at_kill = 0
    while time.monotonic() < deadline and job.poll() is None:
        if ck.exists():
            n_at_kill = len(json.loads(load_checkpoint(ck)["agent"]["records"]))
            if n_at_kill >= 2:
                break
        time.sleep(0.05)
    assert job.poll() is None, "the job finished before it could be killed: " + job.stderr.read()[-2000:]
    os.kill(job.pid, signal.SIGKILL)
    job.wait()
    assert job.returncode == -signal.SIGKILL
    assert not (tmp_path / "killed" / "records.json").exists()
    assert 2 <= n_at_kill < episodes
    resumed = _run_job(tmp_path / "killed", tmp_path / "killed_ckpt", episodes)
    out_r, err_r = resumed.communicate(timeout=600)
    out_f, err_f = full.communicate(timeout=600)
    assert resumed.returncode == 0, err_r[-3000:]
    assert full.returncode == 0, err_f[-3000:]
    assert "resumed_from None" in out_f and "resumed_from None" not in out_r
    rec_full = json.loads((tmp_path / "full" / "records.json").read_text())
    rec_res = json.loads((tmp_path / "killed" / "records.json").read_text())
    assert len(rec_full) == episodes and rec_res == rec_full
    w_full = torch.load(tmp_path / "full" / "weights.pt", weights_only=True)
    w_res = torch.load(tmp_path / "killed" / "weights.pt", weights_only=True)
    assert w_full.keys() == w_res.keys()
    for k in w_full:
        assert torch.equal(w_full[k], w_res[k]), k


def test_time_limit_end_is_stored_as_a_timeout_not_a_terminal_and_actions_in_unit_box():
    # seed 003's N_max ends an episode without a terminal state (time is not in the state): SB3 must
    # bootstrap there, i.e. store the last transition with timeout = 1, while a success or a failure
    # (excessive force, envelope) is terminal with timeout = 0
    agent = SACAgent({**_SMALL, "learning_starts": 10_000, "gradient_steps": 0}, seed=1)
    recs = agent.learn(lambda: PegInHoleEnv(max_episode_time=1.5), None, Budget(episodes=6))
    rb = agent.model.replay_buffer
    ends = np.cumsum([r.n_steps for r in recs]) - 1
    assert rb.pos == ends[-1] + 1
    reasons = [r.failure_reason for r in recs]
    assert "timeout" in reasons and any(x != "timeout" for x in reasons), reasons
    for r, i in zip(recs, ends, strict=True):
        assert rb.dones[i, 0] == 1.0
        assert rb.timeouts[i, 0] == float(r.failure_reason == "timeout"), (r.failure_reason, i)
    inner = np.setdiff1d(np.arange(rb.pos), ends)
    assert not rb.dones[inner, 0].any()
    # SB3 stores the actions scaled to [-1, 1]; unscaled they are the wrenches the env executed
    last = slice(ends[-1] + 1 - recs[-1].n_steps, ends[-1] + 1)
    assert np.all(np.abs(rb.actions[: rb.pos]) <= 1.0)
    np.testing.assert_allclose(
        agent.model.policy.unscale_action(rb.actions[last, 0]),
        agent.last_trace["action"],
        rtol=1e-6,
        atol=1e-6,
    )


def test_observation_scale_reaches_the_replay_buffer_and_act():
    scale = (1 / 70, 1 / 70, 1 / 70, 1 / 4, 1 / 4, 1 / 0.03, 1 / 0.03)
    agent = SACAgent({**_SMALL, "observation_scale": list(scale)}, seed=2)
    agent.learn(_short_env, None, Budget(episodes=2))
    m = agent.model
    env = _short_env()
    obs, _ = env.reset(seed=5)
    a = agent.act(obs)
    ref, _ = m.predict(obs * np.asarray(scale), deterministic=True)
    np.testing.assert_array_equal(a, ref)
    assert m.observation_space.shape == (7,)
    # the buffer holds the scaled state: depth p_z / H in [0, 1], forces / 70 N
    stored = m.replay_buffer.observations[: m.replay_buffer.pos, 0]
    assert np.all((stored[:, 5] >= 0) & (stored[:, 5] <= 1.0 + 1e-9))
    env.close()
    with pytest.raises(ValueError, match="observation_scale"):
        SACConfig(observation_scale=(1.0, -1.0))
    with pytest.raises(ValueError, match="7-d|factors"):
        SACAgent({**_SMALL, "observation_scale": [1.0, 2.0]}, seed=0).build(_short_env())
