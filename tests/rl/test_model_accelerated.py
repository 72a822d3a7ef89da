"""Model-accelerated SAC (seed 003 sec. 4): plain-SAC parity at horizon 0, eq. 28-29 against a hand-computed
target on known dynamics (masking included), the reward on predicted states against the env's, virtual
transitions kept out of the replay buffer, counters."""

from __future__ import annotations

import logging

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3
import torch
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from lfd_torch.rl.episodes import EpisodeTracker
from lfd_torch.rl.model_accelerated import (
    ModelAcceleratedSAC,
    ModelAccelerationConfig,
    PegReward,
    lambda_return,
)
from lfd_torch.rl.sac import SACConfig
from lfd_torch.sim.tasks import PegInHoleEnv

_SMALL = {"gradient_steps": 4, "learning_starts": 8, "batch_size": 16, "progress": False}


@pytest.fixture(autouse=True)
def _one_thread_quiet():
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


def _short_env():
    return PegInHoleEnv(max_episode_time=3.0)  # 6 policy steps


def test_horizon_zero_without_imagination_reproduces_plain_sb3_sac():
    kwargs = SACConfig.from_mapping(_SMALL).sb3_kwargs()
    weights = []
    for cls in (stable_baselines3.SAC, ModelAcceleratedSAC):
        torch.manual_seed(123)
        env = Monitor(EpisodeTracker(_short_env(), seed=5))
        extra = {"acceleration": {"horizon": 0, "imagination": 0}} if cls is ModelAcceleratedSAC else {}
        model = cls("MlpPolicy", env, seed=5, **kwargs, **extra)
        model.learn(total_timesteps=40)
        assert model._n_updates > 0
        if cls is ModelAcceleratedSAC:  # the GP was refitted before every round, and changed nothing
            assert model.gp.n_fits == len(model.round_log) > 1
            assert model.n_imagined_updates == 0 and model.n_real_updates == model._n_updates
        weights.append({k: v.clone() for k, v in model.policy.state_dict().items()})
        weights.append(model.log_ent_coef.detach().clone())
        env.close()
    (plain, plain_alpha, ours, ours_alpha) = weights
    assert plain.keys() == ours.keys()
    for k in plain:
        assert torch.equal(plain[k], ours[k]), k
    assert torch.equal(plain_alpha, ours_alpha)


def _reference_lambda_return(r, d, logp, q, gamma, alpha, lam):
    """Eq. 28-29 written out per sample: sum until the first terminal transition, then stop."""
    n = len(r) - 1

    def y_k(k):
        total = 0.0
        for i in range(k + 1):
            total += gamma**i * r[i]
            if d[i]:
                return total
            total -= gamma**i * alpha * gamma * logp[i]
        return total + gamma ** (k + 1) * q[k]

    return (1 - lam) * sum(lam ** (i - 1) * y_k(i - 1) for i in range(1, n + 1)) + lam**n * y_k(n)


def test_lambda_return_matches_eq_28_29_written_out_with_masks():
    rng = np.random.default_rng(0)
    B, n = 6, 4
    r, logp, q = rng.normal(size=(B, n + 1)), rng.normal(size=(B, n + 1)), rng.normal(size=(B, n + 1))
    d = np.zeros((B, n + 1))
    d[1, 0] = 1  # real terminal transition
    d[2, 2] = 1  # model termination in the middle
    d[3, 4] = 1  # at the last step
    d[4, 1] = d[4, 3] = 1  # a second "termination" after the first changes nothing
    got = lambda_return(*(torch.as_tensor(a) for a in (r, d, logp, q)), 0.9, 0.3, 0.8)
    ref = [_reference_lambda_return(r[b], d[b], logp[b], q[b], 0.9, 0.3, 0.8) for b in range(B)]
    np.testing.assert_allclose(got.numpy()[:, 0], ref, rtol=1e-12)
    # n = 0: SB3's TD(0) target
    got0 = lambda_return(*(torch.as_tensor(a[:, :1]) for a in (r, d, logp, q)), 0.9, 0.3, 0.8)
    np.testing.assert_allclose(
        got0.numpy()[:, 0], r[:, 0] + 0.9 * (1 - d[:, 0]) * (q[:, 0] - 0.3 * logp[:, 0])
    )


def _true_dynamics(x: torch.Tensor) -> torch.Tensor:
    """A known deterministic Delta s for x = (s, a_env): f_z grows by half, p_z grows 12 mm when f_x > 0,
    f_y follows the desired f_x."""
    s, a = x[:, :7], x[:, 7:]
    delta = torch.zeros_like(s)
    delta[:, 1] = a[:, 0] - s[:, 1]
    delta[:, 2] = 0.5 * s[:, 2]
    delta[:, 5] = torch.where(s[:, 0] > 0, 0.012, 0.0)
    delta[:, 6] = 123.0  # replaced by p_z' - p_z (eq. 6)
    return delta


def test_critic_target_is_the_hand_computed_lambda_return_on_known_dynamics():
    env = Monitor(EpisodeTracker(_short_env(), seed=0))
    model = ModelAcceleratedSAC("MlpPolicy", env, seed=0, **SACConfig.from_mapping(_SMALL).sb3_kwargs())
    model.dynamics = _true_dynamics

    def actor(obs):  # deterministic "policy": scaled actions and log-probabilities from the state
        obs = obs.double()
        a = torch.tanh(0.3 * obs[:, [0, 1, 2, 3, 5]] - 0.1)
        return a.float(), (0.01 * obs.sum(-1) - 0.2).float()

    def critic(obs, act):  # twin target critics whose minimum depends on the sign of f_x
        obs, act = obs.double(), act.double()
        q1 = 10 * obs[:, 5:6] + 0.1 * act.sum(-1, keepdim=True)
        return (q1.float(), (q1 + 0.05 * obs[:, :1]).float())

    model.actor.action_log_prob = actor
    model.critic_target = critic
    # s_t+1 of four stored transitions: reaches the depth at model step 2; exceeds 70 N at step 1;
    # a real terminal transition; no termination within n = 4
    nxt = torch.tensor(
        [
            [1.0, 0.0, 20.0, 0.0, 0.0, 0.010, 0.0],
            [-1.0, 0.0, 50.0, 0.1, 0.0, 0.020, 0.0],
            [1.0, 0.0, 10.0, 0.0, 0.0, 0.015, 0.0],
            [-1.0, 0.0, 10.0, 0.0, 0.2, 0.005, 0.0],
        ],
        dtype=torch.float64,
    )
    batch = ReplayBufferSamples(
        observations=nxt - 0.001,
        actions=torch.zeros(4, 5),
        next_observations=nxt,
        dones=torch.tensor([[0.0], [0.0], [1.0], [0.0]]),
        rewards=torch.tensor([[0.1], [-0.2], [0.3], [0.05]]),
    )
    alpha, gamma, lam, H = 0.2, model.gamma, 0.8, 0.030
    n_max = model.reward_fn.n_max
    assert n_max == 6  # the env's N_max (3 s at 2 Hz), taken from the env
    with torch.no_grad():
        y = model.critic_target_values(batch, torch.tensor([[alpha]]))
    low, high = env.action_space.low, env.action_space.high
    refs = []
    for b in range(4):
        s = nxt[b].numpy().copy()
        r, d, lp, q = [float(batch.rewards[b, 0])], [bool(batch.dones[b, 0])], [], []
        for i in range(5):
            a_scaled, logp = actor(torch.as_tensor(s)[None])
            a_scaled = a_scaled.double().numpy()[0]
            q.append(
                min(float(t[0, 0]) for t in critic(torch.as_tensor(s)[None], torch.as_tensor(a_scaled)[None]))
            )
            lp.append(float(logp[0]))
            if i == 4:
                break
            a_env = low + (a_scaled + 1) * (high - low) / 2
            ds = _true_dynamics(torch.as_tensor(np.concatenate([s, a_env]))[None]).numpy()[0]
            s2 = s + ds
            s2[5] = min(max(s2[5], 0.0), H)
            s2[6] = s2[5] - s[5]
            success = s2[5] >= H
            failure = (np.linalg.norm(s2[:3]) > 70 or np.linalg.norm(s2[3:5]) > 4) and not success
            r.append(-1 / n_max + s2[6] / H + (1.0 if success else -1.0 if failure else 0.0))
            d.append(bool(success or failure))
            s = s2
        refs.append(_reference_lambda_return(r, d, lp, q, gamma, alpha, lam))
        if b == 0:
            assert d[1:3] == [False, True]  # depth reached at model step 2 (what follows is masked)
        if b == 1:
            assert d[1] and r[1] < -1  # 75 N at step 1
    np.testing.assert_allclose(y.numpy()[:, 0], refs, rtol=1e-5, atol=1e-5)
    assert y.dtype == torch.float32 and y.shape == (4, 1)
    env.close()


def test_peg_reward_equals_the_env_reward_on_recorded_transitions():
    env = PegInHoleEnv()
    fn = PegReward.from_env(env)
    assert (fn.n_max, fn.goal_depth, fn.force_limit, fn.torque_limit) == (60, 0.030, 70.0, 4.0)
    rng = np.random.default_rng(1)
    rows, reasons, terminal = [], [], []
    starts = [(0.0, "impedance"), (2.0, "impedance"), (0.0, "random"), (3.0, "random")]
    for k, (angle, kind) in enumerate(starts):
        obs, _ = env.reset(seed=k, options={"initial_error": {"lateral": (0.0, 0.0), "angle_deg": angle}})
        done = False
        while not done:
            a = (
                np.array([0, 0, 25.0, 0, 0])
                if kind == "impedance"
                else rng.uniform(env.action_space.low, env.action_space.high)
            )
            nxt, r, term, trunc, info = env.step(a)
            rows.append((obs, nxt, r))
            reasons.append(info["failure_reason"])
            terminal.append((term, info["success"]))
            obs, done = nxt, term or trunc
    env.close()
    s = torch.as_tensor(np.stack([x[0] for x in rows]))
    s2 = torch.as_tensor(np.stack([x[1] for x in rows]))
    r_env = np.array([x[2] for x in rows])
    np.testing.assert_array_equal(fn.consistent(s, s2).numpy(), s2.numpy())  # eq. 6 holds on real data
    r_fn, done_fn = fn(s, None, s2)
    unobservable = np.isin(reasons, ["left_workspace", "physics_instability"])
    assert sum(ok for _, ok in terminal) >= 2  # both impedance episodes succeed
    np.testing.assert_allclose(r_fn.numpy()[~unobservable], r_env[~unobservable], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(
        done_fn.numpy()[~unobservable], np.array([t for t, _ in terminal])[~unobservable]
    )
    # the force / moment limits on synthetic states
    z = torch.zeros(3, 7, dtype=torch.float64)
    nz = z.clone()
    nz[0, 2], nz[1, 3], nz[2, 2] = 70.5, 4.1, 69.0
    r, d = fn(z, None, nz)
    assert d.tolist() == [True, True, False]
    np.testing.assert_allclose(r.numpy(), [-1 / 60 - 1, -1 / 60 - 1, -1 / 60])


class _Recorder(gym.Wrapper):
    """Keeps every real transition the env produced: (obs, action, next obs)."""

    def __init__(self, env):
        super().__init__(env)
        self.seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def reset(self, **kw):
        self._obs, info = self.env.reset(**kw)
        return self._obs, info

    def step(self, action):
        out = self.env.step(action)
        self.seen.append((np.array(self._obs), np.array(action), np.array(out[0])))
        self._obs = out[0]
        return out


def test_imagined_updates_are_counted_and_never_stored_in_the_replay_buffer():
    rec = _Recorder(EpisodeTracker(_short_env(), seed=3))
    model = ModelAcceleratedSAC(
        "MlpPolicy",
        Monitor(rec),
        seed=3,
        acceleration={"horizon": 2, "imagination": 2},
        **SACConfig.from_mapping(_SMALL).sb3_kwargs(),
    )
    model.learn(total_timesteps=30)
    rb = model.replay_buffer
    n_real = len(rec.seen)
    assert rb.pos == n_real == model.num_timesteps  # one stored transition per env step, nothing else
    for i, (o, a, o2) in enumerate(rec.seen):
        np.testing.assert_array_equal(rb.observations[i, 0], o)
        np.testing.assert_array_equal(rb.next_observations[i, 0], o2)
        np.testing.assert_allclose(model.policy.unscale_action(rb.actions[i, 0]), a, rtol=1e-5, atol=1e-5)
    assert model.n_real_updates == model._n_updates > 0
    assert model.n_imagined_updates == 2 * model.n_real_updates
    assert sum(r["n_imagined"] for r in model.round_log) == model.n_imagined_updates
    assert len(model.imagined_history["critic_loss"]) == model.n_imagined_updates
    assert len(model.update_history["critic_loss"]) == model.n_real_updates
    # per real update: 2 model steps for its target; per imagined update 1 + 2
    assert all(r["model_steps"] == r["n_real"] * 2 + r["n_imagined"] * 3 for r in model.round_log)
    assert model.round_log[-1]["gp_n_train"] == min(400, model.round_log[-1]["env_steps"])
    # the GP inputs are in env units: the unscaled actions of the buffer
    obs, act, nxt = model.latest_transitions(5)
    np.testing.assert_allclose(act, [a for _, a, _ in rec.seen[-5:]], rtol=1e-5, atol=1e-5)
    rec.close()


def test_config_rejects_unknown_and_bad_values():
    with pytest.raises(TypeError, match="unknown ModelAccelerationConfig option"):
        ModelAccelerationConfig.from_mapping({"horizn": 3})
    with pytest.raises(ValueError, match="lam"):
        ModelAccelerationConfig(lam=1.5)
    with pytest.raises(ValueError, match="gp_window"):
        ModelAccelerationConfig(gp_window=1)
    base = {"horizon": 2}
    assert ModelAccelerationConfig.from_mapping(base).imagination == 3 and base == {"horizon": 2}
    kwargs = dict(SACConfig.from_mapping(_SMALL).sb3_kwargs(), learning_starts=1)
    with pytest.raises(ValueError, match="learning_starts >= 2"):
        ModelAcceleratedSAC("MlpPolicy", Monitor(EpisodeTracker(_short_env(), seed=0)), **kwargs)


def test_agent_trains_records_counts_and_checkpoints_the_model(tmp_path):
    from lfd_torch.eval.method import Budget
    from lfd_torch.rl.model_accelerated import SACGPAgent

    cfg = dict(_SMALL, checkpoint_dir=str(tmp_path / "ck"))
    agent = SACGPAgent(cfg, acceleration={"horizon": 2, "imagination": 1, "gp_iterations": 5}, seed=1)
    records = agent.learn(_short_env, None, Budget(episodes=4))
    assert [r.episode for r in records] == [0, 1, 2, 3] and all(r.method == "sac_gp" for r in records)
    ext = agent.run_extensions()
    assert (
        ext["sac_gp_updates"]["imagined"] == ext["sac_gp_updates"]["real"] == agent.model.n_real_updates > 0
    )
    split = ext["sac_gp_time_split"]
    assert split["env_s"] > 0 and split["gp_fit_s"] > 0 and split["imagined_update_s"] > 0
    assert len(ext["sac_gp_rounds"]) == len(agent.model.round_log) >= 1
    # a fresh agent restores the GP and the counters from the checkpoint
    back = SACGPAgent(cfg, acceleration={"horizon": 2, "imagination": 1, "gp_iterations": 5}, seed=1)
    back.load_checkpoint(agent.checkpoint_path, env=_short_env())
    assert back.model.n_imagined_updates == agent.model.n_imagined_updates
    q = torch.zeros(3, 12, dtype=torch.float64)
    torch.testing.assert_close(back.model.gp.predict(q), agent.model.gp.predict(q), rtol=0, atol=0)
    other = SACGPAgent(cfg, acceleration={"horizon": 3}, seed=1)
    with pytest.raises(ValueError, match="another acceleration config"):
        other.load_checkpoint(agent.checkpoint_path, env=_short_env())


def test_observation_scale_trains_on_the_scaled_state_while_the_gp_and_reward_see_env_units():
    """With ``observation_scale`` (the sac_scaled setting) the actor, critics and replay buffer use the
    scaled state, as plain SAC's do; the GP is fitted and the reward evaluated in the env's units."""
    from lfd_torch.eval.method import Budget
    from lfd_torch.rl.model_accelerated import SACGPAgent

    scale = np.array([1 / 70] * 3 + [1 / 4] * 2 + [1 / 0.03] * 2)
    agent = SACGPAgent(
        {**_SMALL, "observation_scale": scale.tolist()},
        acceleration={"horizon": 2, "imagination": 1, "gp_iterations": 5},
        seed=2,
    )
    recorders: list[_Recorder] = []
    agent.learn(lambda: recorders.append(_Recorder(_short_env())) or recorders[-1], None, Budget(episodes=3))
    m = agent.model
    rb = m.replay_buffer
    stored = rb.observations[: rb.pos, 0]
    raw = np.array([o for o, _, _ in recorders[0].seen])  # the env's own observations, env units
    assert len(raw) == rb.pos
    env = _short_env()
    obs, _ = env.reset(seed=5)
    ref, _ = m.predict(obs * scale, deterministic=True)
    np.testing.assert_array_equal(agent.act(obs), ref)  # act and training see the same (scaled) state
    env.close()
    # the buffer holds the scaled state; the GP's training inputs are the env's units
    np.testing.assert_allclose(stored, raw * scale, rtol=1e-12, atol=1e-15)
    obs_env, _, _ = m.latest_transitions(rb.pos)
    np.testing.assert_allclose(obs_env, raw, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(m.gp.state()["x"][:, :7].numpy(), raw, rtol=1e-12, atol=1e-15)
    # a model step on scaled states: the GP and PegReward on the env-unit state, the result scaled back
    s = torch.as_tensor(stored[:6])
    a = torch.as_tensor(rb.actions[:6, 0], dtype=torch.float32)
    s_next, r, d = m.model_step(s, a)
    s_env = s / torch.as_tensor(scale)
    x = torch.cat([s_env, m.env_action(a)], dim=-1)
    s_next_env = m.reward_fn.consistent(s_env, s_env + m.gp.predict_mean(x))
    r_ref, d_ref = m.reward_fn(s_env, x[:, 7:], s_next_env)
    torch.testing.assert_close(s_next, s_next_env * torch.as_tensor(scale))
    torch.testing.assert_close(r, r_ref)
    assert torch.equal(d, d_ref)


@pytest.mark.parametrize("mode", ["full", "critic"])
def test_imagined_updates_step_the_actor_and_alpha_only_in_full_mode(mode):
    """``imagined_update='full'`` (Algorithm 1 line 15) steps critics, actor and alpha on every virtual
    batch; ``'critic'`` steps only the critics (and their targets), so the actor and alpha get one
    update per real update, as in plain SAC. Counted by the optimizers' own step counters."""
    model = ModelAcceleratedSAC(
        "MlpPolicy",
        Monitor(EpisodeTracker(_short_env(), seed=4)),
        seed=4,
        acceleration={"horizon": 1, "imagination": 2, "imagined_update": mode, "gp_iterations": 5},
        **SACConfig.from_mapping(_SMALL).sb3_kwargs(),
    )
    model.learn(total_timesteps=30)
    n_real, n_im = model.n_real_updates, model.n_imagined_updates
    assert n_real > 0 and n_im == 2 * n_real

    def steps(opt):
        return {int(s["step"]) for s in opt.state.values()}

    assert steps(model.critic.optimizer) == {n_real + n_im}
    expected = n_real + n_im if mode == "full" else n_real
    assert steps(model.actor.optimizer) == {expected}
    assert steps(model.ent_coef_optimizer) == {expected}
    assert len(model.imagined_history["critic_loss"]) == n_im
    with pytest.raises(ValueError, match="imagined_update"):
        ModelAccelerationConfig(imagined_update="actor")


_TIMING_KEYS = {"gp_fit_s", "real_update_s", "imagined_update_s"}


def _round_log_without_timing(rounds):
    return [{k: v for k, v in r.items() if k not in _TIMING_KEYS} for r in rounds]


@pytest.mark.slow
def test_resumed_run_repeats_the_uninterrupted_run_gp_included(tmp_path):
    """A sac_gp run stopped after 3 episodes and resumed from its checkpoint (a fresh agent, as a
    restarted job) ends with the uninterrupted 5-episode run's training records, weights, GP, update
    counters, every update's losses (real and imagined) and each update round's GP / update log (all
    but the wall times)."""
    from lfd_torch.eval.method import Budget
    from lfd_torch.rl.model_accelerated import SACGPAgent

    accel = {"horizon": 2, "imagination": 1, "gp_iterations": 5, "gp_warm_iterations": 3}

    def agent(folder):
        return SACGPAgent(dict(_SMALL, checkpoint_dir=str(tmp_path / folder)), acceleration=accel, seed=3)

    full = agent("full")
    rec_full = full.learn(_short_env, None, Budget(episodes=5))
    first = agent("part")
    first.learn(_short_env, None, Budget(episodes=3))
    assert first.model.n_real_updates > 0, "the interruption must come after the first GP fit"
    resumed = agent("part")
    rec_res = resumed.learn(_short_env, None, Budget(episodes=5))
    assert resumed.resumed_from == 3
    drop = {"duration_s"}
    assert [{k: v for k, v in r.as_dict().items() if k not in drop} for r in rec_res] == [
        {k: v for k, v in r.as_dict().items() if k not in drop} for r in rec_full
    ]
    for k, v in full.model.policy.state_dict().items():
        assert torch.equal(v, resumed.model.policy.state_dict()[k]), k
    a, b = full.model, resumed.model
    assert (a.n_real_updates, a.n_imagined_updates) == (b.n_real_updates, b.n_imagined_updates)
    assert a.update_history == b.update_history and a.imagined_history == b.imagined_history
    ga, gb = a.gp.state(), b.gp.state()
    assert ga["n_fits"] == gb["n_fits"] and torch.equal(ga["x"], gb["x"]) and torch.equal(ga["y"], gb["y"])
    for k, v in ga["gp_state"].items():
        assert torch.equal(v, gb["gp_state"][k]), k
    q = torch.zeros(3, 12, dtype=torch.float64)
    torch.testing.assert_close(a.gp.predict(q), b.gp.predict(q), rtol=0, atol=0)
    ext_a, ext_b = full.run_extensions(), resumed.run_extensions()
    assert ext_a["sac_gp_updates"] == ext_b["sac_gp_updates"]
    assert len(ext_a["sac_gp_rounds"]) == a.n_real_updates // _SMALL["gradient_steps"]
    assert _round_log_without_timing(ext_b["sac_gp_rounds"]) == _round_log_without_timing(
        ext_a["sac_gp_rounds"]
    )
    # the per-episode wall-time split covers every episode, the restored ones too (their measured
    # times; the checkpoint time of the episode whose checkpoint was resumed is not known: NaN)
    ta, tb = ext_a["sac_timing"], ext_b["sac_timing"]
    assert len(ta) == len(tb) == 5 and [r.keys() for r in ta] == [r.keys() for r in tb]
    assert np.isnan(tb[2]["checkpoint_s"]) and all(np.isfinite(r["checkpoint_s"]) for r in ta)
    assert all(np.isfinite(r["env_s"]) and r["env_s"] > 0 for r in tb)
    assert ext_b["sac_gp_time_split"]["env_s"] == pytest.approx(sum(r["env_s"] for r in tb))
