"""Why model-accelerated SAC (``sac_gp``) drives the peg out of the envelope in the quick run: the
measurements behind the README's note (GP section, "Why sac_gp leaves the envelope").

Sub-command ``train``: an instrumented :class:`~lfd_torch.rl.model_accelerated.SACGPAgent` run on
``PegInHole-v0`` with the quick experiment's settings (``conf/method/sac_gp.yaml``, 12 episodes, seed 0;
``--set`` / ``--accel`` override :class:`~lfd_torch.rl.sac.SACConfig` /
:class:`~lfd_torch.rl.model_accelerated.ModelAccelerationConfig` fields). After every episode's update
round it reads the whole replay buffer (the env's transitions only; the buffer does not wrap in these
runs) and records, in the env's units:

* **GP error on held-out transitions**: the GP as fitted *before* the latest episode (a snapshot kept
  from the previous round) on that episode's transitions -- one-step RMSE of ``s'`` per state
  dimension against "no change" (``s' = s``), and the 4-step open-loop error along the episode with
  the executed actions; predicted states made consistent with eq. 6 as in the rollouts.
* **Reward on predicted states**: :class:`PegReward` on the real ``s'`` against the stored reward (it
  must agree except at ``left_workspace``), and on the GP's ``s'`` (reward error, termination
  confusion against the real outcome of each transition).
* **Targets on the same batch** (the whole buffer): plain SAC's ``y^0``, each n-step target ``y^k``
  (k = 1..4) and the lambda-return ``y^lambda``, overall and split by the real transition's
  successor (terminal by the envelope / other terminal / the step before an envelope exit / the
  rest); the current critic's Q on the buffer actions beside them.
* **Imagined transitions**: for the buffer's states and the current policy's actions, how often the
  model's termination fires per step of a 4-step rollout, against the real per-step termination
  rate by outcome; Q of the imagined transitions and their targets against the real ones; the share
  of predicted states outside the range of the real states.
* **Actor**: alpha, mean ``log pi``, the deterministic action at a fixed start state and over the
  buffer's states (env units, ``|(f_x, f_y)|``), and ``--eval`` real evaluation episodes of the
  deterministic actor from fixed training-distribution starts (outcome, steps, actions), each with
  the model's closed-loop prediction of the same episode (the actor acting on predicted states).

Sub-command ``summary DIR`` tabulates the ``train_*.json`` files of ``DIR`` per round (actor drift,
Q against its targets, termination rates, evaluation outcomes) and pools the GP's held-out error
(``--out`` writes it as JSON).

Sub-command ``quality JOB_DIR`` (seed 003 Fig. 8 and the GP's quality, no training): loads a sac_gp
job's ``checkpoints/last.pt`` + ``last_model.pt`` (the GP of the job's last update round, fitted on the
buffer's latest ``gp_window`` transitions) and measures, with the same helpers as ``train``'s
read-out: the one-step RMSE per state dimension against "no change" and the calibration (share of
errors within 1 / 2 predicted sd, latent and with the fitted noise) on its training set, on the older
real transitions of the buffer (held out) and on the final evaluation's episodes replayed from their
starts (held out; each replay checked against the job's record); the trained actor at the first
replayed start (``train``'s start-state read-out: action, Q, the entropy / Q split of the actor-loss
gradient); ``--fig`` draws one replayed episode (real, one-step and open-loop predictions per
dimension). ``--out`` gets the JSON.

The run writes ``--out`` (one small JSON) and skips a run whose output exists (``--force`` reruns):
each variant is one resumable piece. Run from the repository root with ``PYTHONPATH=$PWD``, one torch
thread, e.g. ``python experiments/sac_gp_diagnose.py train --out results/sac_gp_diagnosis/train_seed0.json``.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from lfd_torch.eval.method import Budget
from lfd_torch.rl.model_accelerated import ModelAcceleratedSAC, SACGPAgent
from lfd_torch.rl.sac import SAC
from lfd_torch.sim.tasks import PegInHoleEnv

DIMS = ["f_x", "f_y", "f_z", "m_x", "m_y", "p_z", "dp_z"]
UNITS = ["N", "N", "N", "Nm", "Nm", "mm", "mm"]
TO_UNITS = np.array([1, 1, 1, 1, 1, 1e3, 1e3])  # p_z, dp_z reported in mm


def _make_env() -> PegInHoleEnv:
    return PegInHoleEnv(force_limit=70.0)


def _outcome(rec: dict[str, Any]) -> str:
    if rec["success"]:
        return "success"
    if rec["failure_reason"] == "left_workspace":
        return "left_workspace:" + rec["extras"].get("failure_detail", "").split(" ")[1]
    return str(rec["failure_reason"])


def _r(x: Any, nd: int = 4) -> Any:
    """Rounded floats for a small JSON."""
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_r(v, nd) for v in np.asarray(x).tolist()]
    return round(float(x), nd)


# ------------------------------------------------------------------------------------ buffer
def _buffer(m: ModelAcceleratedSAC, outcomes: list[str]) -> dict[str, Any]:
    """The replay buffer's transitions in env units, with each transition's episode and the label of its
    successor: ``env_exit`` (the transition ends the episode at the envelope), ``terminal`` (success or
    force), ``timeout``, ``pre_exit`` (the next transition ends at the envelope), ``other``."""
    rb = m.replay_buffer
    assert rb is not None and not rb.full, "the diagnosis assumes the buffer has not wrapped"
    n = rb.pos
    obs_sb3 = np.asarray(rb.observations[:n, 0], np.float64)
    nxt_sb3 = np.asarray(rb.next_observations[:n, 0], np.float64)
    obs = m.env_observation(torch.as_tensor(obs_sb3)).numpy()
    nxt = m.env_observation(torch.as_tensor(nxt_sb3)).numpy()
    a_scaled = np.asarray(rb.actions[:n, 0], np.float64)
    rew = np.asarray(rb.rewards[:n, 0], np.float64)
    done = np.asarray(rb.dones[:n, 0], np.float64)
    tout = np.asarray(rb.timeouts[:n, 0], np.float64)
    ends = np.flatnonzero((done > 0) | (tout > 0))
    ep = np.searchsorted(ends, np.arange(n))  # episode index of each transition
    label = np.array(["other"] * n, dtype=object)
    for k, e in enumerate(ends):
        o = outcomes[k]
        label[e] = (
            "timeout" if tout[e] > 0 else ("env_exit" if o.startswith("left_workspace") else "terminal")
        )
        if o.startswith("left_workspace") and e > 0 and ep[e - 1] == k:
            label[e - 1] = "pre_exit"
    return {
        "n": n,
        "obs": obs,
        "nxt": nxt,
        "obs_sb3": obs_sb3,
        "nxt_sb3": nxt_sb3,
        "a_scaled": a_scaled,
        "a_env": np.asarray(m.policy.unscale_action(a_scaled), np.float64),
        "rew": rew,
        "done": done * (1 - tout),
        "ep": ep,
        "label": label,
        "n_episodes_complete": len(ends),
    }


def _samples(b: dict[str, Any], idx: np.ndarray) -> ReplayBufferSamples:
    t = lambda x: torch.as_tensor(x[idx], dtype=torch.float64)  # noqa: E731
    return ReplayBufferSamples(
        observations=t(b["obs_sb3"]),
        actions=t(b["a_scaled"]).to(torch.float32),
        next_observations=t(b["nxt_sb3"]),
        dones=t(b["done"]).reshape(-1, 1),
        rewards=t(b["rew"]).reshape(-1, 1),
    )


def _model_next(
    m: ModelAcceleratedSAC, gp_predict: Any, s: torch.Tensor, a_env: torch.Tensor
) -> torch.Tensor:
    """The GP's successor (consistent with eq. 6) of ``s`` (B, 7) under env-unit actions (B, 5)."""
    x = torch.cat([s, a_env], dim=-1)
    return m.reward_fn.consistent(s, s + gp_predict(x))


# ------------------------------------------------------------------------------------ GP error
def _gp_step_errors(
    m: ModelAcceleratedSAC, gp: Any, s: torch.Tensor, a: torch.Tensor, s1: torch.Tensor
) -> dict[str, np.ndarray]:
    """One-step errors of ``gp`` on real transitions ``(s (n, 7), a (n, 5), s1 (n, 7))`` (env units), in
    the reporting units (``TO_UNITS``; (n, 7) each): ``err`` of the successor made consistent with eq. 6
    (as in the rollouts), ``nochange`` of "no change" (``s' = s``, i.e. ``dp_z' = 0``), ``raw_err`` of
    ``s + mean`` (the GP's own prediction, for calibration), ``sd`` the latent predictive sd (eq. 27)
    and ``sd_noisy`` the sd of a new observation (latent variance plus the fitted noise)."""
    x = torch.cat([s, a], -1)
    with torch.no_grad():
        pred = _model_next(m, gp.predict_mean, s, a)
        mean, var = gp.predict(x)
    noise = gp.noise.to(torch.float64)
    if gp.standardize:  # the noise lives in the standardised output space
        noise = noise * gp._stats["y_std"].to(torch.float64) ** 2
    nochange = (s - s1).numpy() * TO_UNITS
    nochange[:, 6] = s1[:, 6].numpy() * 1e3  # "no change" of the state means dp_z' = 0
    return {
        "err": (pred - s1).numpy() * TO_UNITS,
        "nochange": nochange,
        "raw_err": ((s + mean) - s1).numpy() * TO_UNITS,
        "sd": np.sqrt(var.numpy()) * TO_UNITS,
        "sd_noisy": np.sqrt(var.numpy() + noise.numpy()) * TO_UNITS,
    }


def _open_loop(m: ModelAcceleratedSAC, gp: Any, s0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The GP's open-loop prediction from states ``s0`` (B, 7) under the executed actions
    ``actions`` (k, B, 5), each step made consistent with eq. 6: states (k, B, 7), env units."""
    out, st = [], s0
    with torch.no_grad():
        for a in actions:
            st = _model_next(m, gp.predict_mean, st, a)
            out.append(st)
    return torch.stack(out)


def _gp_heldout(m: ModelAcceleratedSAC, gp_prev: Any, b: dict[str, Any], episode: int) -> dict[str, Any]:
    """One-step and 4-step error of the previous round's GP on episode ``episode``'s transitions."""
    idx = np.flatnonzero(b["ep"] == episode)
    s = torch.as_tensor(b["obs"][idx])
    a = torch.as_tensor(b["a_env"][idx])
    s1 = torch.as_tensor(b["nxt"][idx])
    e = _gp_step_errors(m, gp_prev, s, a, s1)
    out: dict[str, Any] = {
        "episode": int(episode),
        "n": len(idx),
        "gp_n_train": int(gp_prev.n_train),
        "rmse_1step": _r(np.sqrt((e["err"] ** 2).mean(0))),
        "rmse_nochange": _r(np.sqrt((e["nochange"] ** 2).mean(0))),
        "within_2sd": _r((np.abs(e["raw_err"]) <= 2 * e["sd"] + 1e-12).mean(0), 3),
    }
    # 4-step open-loop along the episode with the executed actions
    k = 4
    if len(idx) > k:
        starts = np.arange(len(idx) - k)
        st = _open_loop(m, gp_prev, s[starts], torch.stack([a[starts + j] for j in range(k)]))[-1]
        e4 = (st - s1[starts + k - 1]).numpy() * TO_UNITS
        base4 = (s[starts] - s1[starts + k - 1]).numpy() * TO_UNITS
        out["rmse_4step"] = _r(np.sqrt((e4**2).mean(0)))
        out["rmse_4step_nochange"] = _r(np.sqrt((base4**2).mean(0)))
        out["n_4step"] = int(len(starts))
    return out


# ------------------------------------------------------------------------------------ reward
def _reward_check(m: ModelAcceleratedSAC, gp_prev: Any, b: dict[str, Any], idx: np.ndarray) -> dict[str, Any]:
    """PegReward on real and on predicted successors against the env's stored reward."""
    s = torch.as_tensor(b["obs"][idx])
    a = torch.as_tensor(b["a_env"][idx])
    s1 = torch.as_tensor(b["nxt"][idx])
    r_real, d_real = m.reward_fn(s, a, s1)
    with torch.no_grad():
        s1p = _model_next(m, gp_prev.predict_mean, s, a)
    r_pred, d_pred = m.reward_fn(s, a, s1p)
    rew = b["rew"][idx]
    lab = b["label"][idx]
    diff = np.abs(r_real.numpy() - rew)
    mism = diff > 1e-6  # the buffer stores rewards in float32
    out: dict[str, Any] = {
        "n": len(idx),
        "real_state_mismatch_by_label": dict(Counter(str(x) for x in lab[mism])),
        "real_state_max_abs_diff_except_env_exit": float(diff[lab != "env_exit"].max()),
        "real_state_mismatch_examples": [
            {
                "label": str(lab[i]),
                "s_next": _r(b["nxt"][idx[i]], 5),
                "stored_reward": _r(rew[i], 5),
                "peg_reward": _r(r_real[i], 5),
                "peg_terminal": bool(d_real[i]),
                "stored_done": bool(b["done"][idx[i]]),
            }
            for i in np.flatnonzero(mism & (lab != "env_exit"))[:3]
        ],
        "pred_reward_rmse": _r(np.sqrt(((r_pred.numpy() - rew) ** 2).mean())),
        "pred_reward_rmse_nonterminal": _r(
            np.sqrt(((r_pred.numpy() - rew)[b["done"][idx] == 0] ** 2).mean())
        ),
    }
    conf: dict[str, dict[str, int]] = {}
    for lbl in ("env_exit", "terminal", "timeout", "pre_exit", "other"):
        sel = lab == lbl
        if sel.any():
            conf[lbl] = {"n": int(sel.sum()), "model_terminates": int(d_pred.numpy()[sel].sum())}
    out["model_termination_by_real_label"] = conf
    return out


# ------------------------------------------------------------------------------------ targets
def _targets(m: ModelAcceleratedSAC, b: dict[str, Any], idx: np.ndarray) -> dict[str, Any]:
    """y^0, y^k (k = 1..horizon), y^lambda and Q on the same batch, overall and by successor label."""
    batch = _samples(b, idx)
    alpha = torch.exp(m.log_ent_coef.detach())
    acc = m.acceleration
    n = max(acc.horizon, 4)
    ys: dict[str, np.ndarray] = {}
    with torch.no_grad():
        torch.manual_seed(123)
        ys["y0"] = SAC.critic_target_values(m, batch, alpha).reshape(-1).double().numpy()
        for k in range(1, n + 1):
            m.acceleration = replace(acc, horizon=k, lam=1.0)
            torch.manual_seed(123)
            ys[f"y{k}"] = m.critic_target_values(batch, alpha).reshape(-1).double().numpy()
        m.acceleration = replace(acc, horizon=n, lam=acc.lam)
        torch.manual_seed(123)
        ys["ylam"] = m.critic_target_values(batch, alpha).reshape(-1).double().numpy()
        m.acceleration = acc
        q = torch.min(torch.cat(m.critic(batch.observations, batch.actions), 1), 1).values.double().numpy()
    lab = b["label"][idx]
    out: dict[str, Any] = {"alpha": _r(alpha.item()), "q_buffer_mean": _r(q.mean())}
    for name, y in ys.items():
        out[name + "_mean"] = _r(y.mean())
    out["ylam_minus_y0_mean"] = _r((ys["ylam"] - ys["y0"]).mean())
    by: dict[str, dict[str, Any]] = {}
    for lbl in ("env_exit", "terminal", "pre_exit", "other", "timeout"):
        sel = lab == lbl
        if sel.any():
            by[lbl] = {"n": int(sel.sum()), "q": _r(q[sel].mean())}
            by[lbl].update({k: _r(v[sel].mean()) for k, v in ys.items()})
    out["by_label"] = by
    return out


# ------------------------------------------------------------------------------------ imagination
def _imagined(m: ModelAcceleratedSAC, b: dict[str, Any], idx: np.ndarray) -> dict[str, Any]:
    """Termination rate of model rollouts under the current policy vs real termination rates; Q and
    targets of virtual transitions (as built in ``after_gradient_step``) vs real ones."""
    s0 = torch.as_tensor(b["obs_sb3"][idx])
    lo, hi = b["obs_sb3"].min(0), b["obs_sb3"].max(0)
    alive = torch.ones(len(idx), dtype=torch.bool)
    step_rate, outside = [], []
    alpha = torch.exp(m.log_ent_coef.detach())
    with torch.no_grad():
        torch.manual_seed(321)
        a, _ = m.actor.action_log_prob(s0)
        s1, r1, d1 = m.model_step(s0, a)
        virtual = ReplayBufferSamples(
            observations=s0,
            actions=a,
            next_observations=s1,
            dones=d1.double().reshape(-1, 1),
            rewards=r1.reshape(-1, 1),
        )
        q_virtual = torch.min(torch.cat(m.critic(s0, a), 1), 1).values.double()
        y_virtual = m.critic_target_values(virtual, alpha).reshape(-1).double()
        s = s0
        for _ in range(4):
            a, _ = m.actor.action_log_prob(s)
            s, _, d = m.model_step(s, a)
            step_rate.append(float((d & alive).sum()) / max(int(alive.sum()), 1))
            out_rng = ((s.numpy() < lo - 1e-9) | (s.numpy() > hi + 1e-9)).any(1)
            outside.append(float(out_rng[alive.numpy()].mean()) if alive.any() else 0.0)
            alive = alive & ~d
        r_batch = _samples(b, idx)
        y_real = m.critic_target_values(r_batch, alpha).reshape(-1).double()
    lab = b["label"][idx]
    real_rate = {
        "all_terminal": float(b["done"][idx].mean()),
        "env_exit": float((lab == "env_exit").mean()),
        "terminal_success_or_force": float((lab == "terminal").mean()),
    }
    return {
        "model_termination_rate_per_step": _r(step_rate),
        "model_rollout_alive_after_4": _r(float(alive.double().mean())),
        "real_termination_rate_per_step": {k: _r(v) for k, v in real_rate.items()},
        "predicted_outside_real_range": _r(outside),
        "virtual_reward_mean": _r(r1.mean()),
        "real_reward_mean": _r(b["rew"][idx].mean()),
        "q_virtual_mean": _r(q_virtual.mean()),
        "y_virtual_mean": _r(y_virtual.mean()),
        "y_real_mean": _r(y_real.mean()),
        "virtual_done_rate": _r(d1.double().mean()),
    }


# ------------------------------------------------------------------------------------ actor
def _actor(m: ModelAcceleratedSAC, b: dict[str, Any], start_obs: np.ndarray) -> dict[str, Any]:
    with torch.no_grad():
        s = torch.as_tensor(b["obs_sb3"])
        a_det = m.actor(s, deterministic=True).numpy()
        _, logp = m.actor.action_log_prob(s)
        s0 = m.sb3_observation(torch.as_tensor(start_obs[None]))
        a0 = m.actor(s0, deterministic=True).numpy()
        q0 = torch.min(torch.cat(m.critic(s0, torch.as_tensor(a0)), 1), 1).values.item()
    a_env = m.policy.unscale_action(a_det)
    fxy = np.linalg.norm(a_env[:, :2], axis=1)
    g_ent, g_q = _actor_pull(m, s0)
    return {
        "start_grad_entropy_term": _r(g_ent, 5),
        "start_grad_q_term": _r(g_q, 5),
        "start_grad_ratio_q_to_entropy": _r(np.linalg.norm(g_q) / max(np.linalg.norm(g_ent), 1e-12), 4),
        "alpha": _r(float(torch.exp(m.log_ent_coef.detach()))),
        "logp_mean": _r(logp.mean()),
        "start_action": _r(m.policy.unscale_action(a0)[0], 3),
        "q_start": _r(q0),
        "buffer_action_mean": _r(a_env.mean(0), 3),
        "buffer_fxy_mean": _r(fxy.mean(), 3),
        "buffer_fxy_max": _r(fxy.max(), 3),
        "buffer_executed_fxy_mean": _r(np.linalg.norm(b["a_env"][:, :2], axis=1).mean(), 3),
    }


def _actor_pull(m: ModelAcceleratedSAC, s0: torch.Tensor, n: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Gradients of the actor loss ``alpha log pi(a|s0) - min Q(s0, a)`` (reparameterised, ``n`` samples)
    with respect to the Gaussian's mean (pre-tanh, (5,)) at the start state, split into the entropy
    term (its tanh correction pulls the mean to 0, the centre of the action box) and the Q term."""
    with torch.no_grad():
        mean, log_std, _ = m.actor.get_action_dist_params(s0.to(torch.float32))
    alpha = float(torch.exp(m.log_ent_coef.detach()))
    gen = torch.Generator().manual_seed(7)
    eps = torch.randn((n, mean.shape[1]), generator=gen)
    out = []
    for term in ("entropy", "q"):
        mu = mean.detach().repeat(n, 1).requires_grad_(True)
        std = log_std.detach().exp().repeat(n, 1)
        u = mu + std * eps
        a = torch.tanh(u)
        if term == "entropy":  # SB3's squashed Gaussian log-likelihood (epsilon 1e-6)
            logp = torch.distributions.Normal(mu, std).log_prob(u).sum(-1)
            logp = logp - torch.log(1 - a**2 + 1e-6).sum(-1)
            loss = alpha * logp.mean()
        else:
            s_rep = s0.to(torch.float32).repeat(n, 1)
            loss = -torch.min(torch.cat(m.critic(s_rep, a), 1), 1).values.mean()
        (g,) = torch.autograd.grad(loss, mu)
        out.append(g.sum(0).numpy())  # d(mean over samples)/d(mean of the Gaussian)
    return out[0], out[1]


def _eval_episodes(m: ModelAcceleratedSAC, env: PegInHoleEnv, n: int) -> list[dict[str, Any]]:
    """Deterministic-actor episodes from fixed starts, each with the model's closed-loop prediction."""
    out = []
    for k in range(n):
        obs, _ = env.reset(seed=90_000 + k)
        s_pred = m.sb3_observation(torch.as_tensor(obs[None], dtype=torch.float64))
        acts, real_states, pred_states, pred_done = [], [obs.copy()], [obs.copy()], None
        done, steps, info = False, 0, {}
        while not done:
            with torch.no_grad():
                a = m.actor(m.sb3_observation(torch.as_tensor(obs[None])), deterministic=True).numpy()
            a_env = m.policy.unscale_action(a)[0]
            obs, _, term, trunc, info = env.step(a_env)
            done = term or trunc
            acts.append(a_env)
            real_states.append(obs.copy())
            if steps < 8:  # the model's closed-loop prediction of the same episode (8 steps at most)
                with torch.no_grad():
                    ap = m.actor(s_pred, deterministic=True)
                    s_pred, _, dp = m.model_step(s_pred, ap)
                pred_states.append(m.env_observation(s_pred)[0].numpy().copy())
                if pred_done is None and bool(dp[0]):
                    pred_done = steps + 1
            steps += 1
        acts_a = np.asarray(acts)
        reason = "success" if info["success"] else str(info["failure_reason"])
        if reason == "left_workspace":
            reason += ":" + str(info.get("failure_detail", "")).split(" ")[1]
        kk = min(len(pred_states), len(real_states))
        out.append(
            {
                "outcome": reason,
                "n_steps": steps,
                "action_mean": _r(acts_a.mean(0), 3),
                "fxy_max": _r(np.linalg.norm(acts_a[:, :2], axis=1).max(), 3),
                "real_pz_mm": _r(np.asarray(real_states)[:kk, 5] * 1e3, 3),
                "pred_pz_mm": _r(np.asarray(pred_states)[:kk, 5] * 1e3, 3),
                "real_fz": _r(np.asarray(real_states)[:kk, 2], 2),
                "pred_fz": _r(np.asarray(pred_states)[:kk, 2], 2),
                "pred_terminates_at_step": pred_done,
            }
        )
    return out


# ------------------------------------------------------------------------------------ train
def train(
    episodes: int, seed: int, overrides: dict[str, Any], accel: dict[str, Any], n_eval: int
) -> dict[str, Any]:
    """Instrumented sac_gp run (see the module docstring)."""
    torch.set_num_threads(1)
    probe = _make_env()
    start_obs, _ = probe.reset(seed=0)
    probe.close()
    eval_env = _make_env()
    cfg = {"progress": False, "log_dir": None, "checkpoint_dir": None, "eval_every": 1, **overrides}
    agent = SACGPAgent(cfg, acceleration=accel, seed=seed)
    rows: list[dict[str, Any]] = []
    state: dict[str, Any] = {"gp_prev": None, "rounds_seen": 0}
    t0 = time.perf_counter()

    def _read_out(m: ModelAcceleratedSAC, a: SACGPAgent, row: dict[str, Any]) -> None:
        b = _buffer(m, [_outcome(r.as_dict()) for r in a.records])
        idx = np.arange(b["n"])
        row["losses"] = {k: _r(np.mean(m.update_history[k][-50:])) for k in ("critic_loss", "actor_loss")}
        if m.imagined_history["critic_loss"]:
            row["imagined_losses"] = {  # (no actor loss with imagined_update='critic')
                k: _r(np.mean(m.imagined_history[k][-150:]))
                for k in ("critic_loss", "actor_loss")
                if m.imagined_history[k]
            }
        if state["gp_prev"] is not None:
            row["gp_heldout"] = _gp_heldout(m, state["gp_prev"], b, b["n_episodes_complete"] - 1)
            row["reward"] = _reward_check(m, state["gp_prev"], b, idx)
        row["targets"] = _targets(m, b, idx)
        row["imagined"] = _imagined(m, b, idx)
        row["actor"] = _actor(m, b, start_obs)
        if n_eval > 0:
            row["eval"] = _eval_episodes(m, eval_env, n_eval)
        state["gp_prev"] = copy.deepcopy(m.gp)

    def hook(a: SACGPAgent, n_done: int) -> None:
        m = a.model
        assert m is not None
        rec = a.records[-1].as_dict()
        row: dict[str, Any] = {
            "episode": n_done - 1,
            "outcome": _outcome(rec),
            "return": _r(rec["return"]),
            "n_steps": rec["n_steps"],
            "n_updates": int(m._n_updates),
            "n_imagined": int(m.n_imagined_updates),
            "wall_s": _r(time.perf_counter() - t0, 1),
        }
        if m._n_updates > 0 and len(m.round_log) > state["rounds_seen"]:
            state["rounds_seen"] = len(m.round_log)
            # the read-out must not change the run: its own torch RNG stream, the round's counters kept
            saved_round = dict(m._round)
            with torch.random.fork_rng():
                _read_out(m, a, row)
            m._round = saved_round
        rows.append(row)
        msg = f"ep {row['episode']:3d} {row['outcome']:26s} n {row['n_steps']:2d} R {row['return']:+.2f}"
        if "actor" in row:
            t = row["targets"]
            msg += (
                f" alpha {row['actor']['alpha']:.3f} a0 {row['actor']['start_action']}"
                f" y0 {t['y0_mean']:+.2f} ylam {t['ylam_mean']:+.2f} Q {t['q_buffer_mean']:+.2f}"
                f" model-term/step {row['imagined']['model_termination_rate_per_step']}"
                f" real {row['imagined']['real_termination_rate_per_step']['all_terminal']:.3f}"
            )
            if "eval" in row:
                msg += " eval " + ",".join(f"{e['outcome']}/{e['n_steps']}" for e in row["eval"])
            if "gp_heldout" in row:
                g = row["gp_heldout"]
                msg += f"\n      gp 1-step rmse {g['rmse_1step']} no-change {g['rmse_nochange']}"
        print(msg, flush=True)

    agent.evaluation_hook = hook
    try:
        agent.learn(_make_env, None, Budget(episodes=episodes))
    finally:
        eval_env.close()
    return {
        "seed": seed,
        "episodes": episodes,
        "sac_overrides": overrides,
        "acceleration": accel,
        "start_obs": _r(start_obs, 6),
        "units": dict(zip(DIMS, UNITS, strict=True)),
        "rows": rows,
    }


# ------------------------------------------------------------------------------------ quality
def _load_job(job_dir: Path) -> tuple[Any, SACGPAgent, Any]:
    """The job's resolved config, its :class:`SACGPAgent` restored from ``checkpoints/last.pt`` (with
    ``last_model.pt``: the GP of the last update round) and a rollout env built as the runner builds it."""
    from omegaconf import OmegaConf

    from lfd_torch.eval.pipeline import build_method, make_env

    cfg = OmegaConf.load(job_dir / "resolved_config.yaml")
    agent = build_method(cfg.method)
    if not isinstance(agent, SACGPAgent):
        raise ValueError(f"{job_dir}: method {cfg.method.name!r} is not a sac_gp agent")
    ck = job_dir / "checkpoints" / "last.pt"
    if not ck.exists():
        raise FileNotFoundError(f"{ck}: the job has no checkpoint")
    agent.load_checkpoint(ck, env=make_env(cfg, agent.env_requirements()))
    return cfg, agent, make_env(cfg, agent.env_requirements())


def _replay(agent: SACGPAgent, env: Any, spec: Any) -> dict[str, np.ndarray]:
    """One evaluation episode of the trained deterministic actor from ``spec``'s reset (as
    ``run_episode`` starts it): states (T + 1, 7) and the executed actions (T, 5), env units."""
    obs, _ = env.reset(seed=int(spec.seed), options=spec.reset_options())
    states, actions, info, done = [obs.copy()], [], {}, False
    while not done:
        a = agent.act(obs)
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
        states.append(obs.copy())
        actions.append(np.asarray(a, np.float64))
    return {
        "states": np.asarray(states, np.float64),
        "actions": np.asarray(actions, np.float64),
        "success": bool(info["success"]),
        "failure_reason": info.get("failure_reason"),
    }


def _calibration(e: dict[str, np.ndarray]) -> dict[str, Any]:
    """RMSE against "no change" and the share of errors within 1 / 2 predicted sd, per dimension."""
    rm, base = np.sqrt((e["err"] ** 2).mean(0)), np.sqrt((e["nochange"] ** 2).mean(0))
    raw = np.abs(e["raw_err"])
    return {
        "n": int(len(e["err"])),
        "rmse_1step": dict(zip(DIMS, _r(rm), strict=True)),
        "rmse_nochange": dict(zip(DIMS, _r(base), strict=True)),
        "rmse_ratio_to_nochange": {
            k: (_r(x / y, 3) if y > 0 else None) for k, x, y in zip(DIMS, rm, base, strict=True)
        },
        "within_1sd_latent": dict(zip(DIMS, _r((raw <= e["sd"]).mean(0), 3), strict=True)),
        "within_2sd_latent": dict(zip(DIMS, _r((raw <= 2 * e["sd"]).mean(0), 3), strict=True)),
        "within_1sd_with_noise": dict(zip(DIMS, _r((raw <= e["sd_noisy"]).mean(0), 3), strict=True)),
        "within_2sd_with_noise": dict(zip(DIMS, _r((raw <= 2 * e["sd_noisy"]).mean(0), 3), strict=True)),
    }


def quality(job_dir: Path, fig_path: Path | None, per_angle: int = 1) -> dict[str, Any]:
    """Fig. 8 and the GP's held-out quality for a finished (or checkpointed) sac_gp job.

    The GP is the one of the job's last update round, fitted on the latest ``gp_window`` real
    transitions of the replay buffer (checked against the GP's stored training inputs). Held-out sets:
    (a) the older real transitions in the buffer (earlier policies), (b) the final evaluation's
    episodes, replayed: the first ``per_angle`` episodes of each angle of the job's ``angular_error``
    condition, plus the recorded success with the most steps (else the longest recorded episode)
    (same starts, deterministic actor; each replay is checked against the recorded outcome and step
    count where ``results.json`` has it). Fig. 8: the replayed episode that succeeded after the most
    steps (else the longest), each state dimension real against the GP's one-step
    prediction (+- 2 predictive sd) and its open-loop prediction from the first state under the
    executed actions."""
    from omegaconf import OmegaConf

    from lfd_torch.eval.conditions import make_episode_specs

    torch.set_num_threads(1)
    cfg, agent, env = _load_job(job_dir)
    m = agent.model
    assert m is not None
    gp = m.gp
    rb = m.replay_buffer
    assert rb is not None
    size = rb.buffer_size if rb.full else rb.pos
    obs, act, nxt = m.latest_transitions(size)
    w = int(m.acceleration.gp_window)
    x_gp = gp.state()["x"].numpy()
    if not np.array_equal(x_gp, np.concatenate([obs, act], 1)[-len(x_gp) :]):
        raise RuntimeError(f"{job_dir}: the GP's training inputs are not the buffer's latest {len(x_gp)}")
    out: dict[str, Any] = {
        "job": str(job_dir),
        "train_episodes": len(agent.records),
        "buffer_transitions": int(size),
        "gp_n_train": int(gp.n_train),
        "gp_window": w,
        "gp_noise_var": _r(gp.noise.numpy(), 6),
        "gp_lml": _r(gp.log_marginal_likelihood(), 2),
        "alpha": _r(float(torch.exp(m.log_ent_coef.detach()).item()), 6)
        if m.log_ent_coef is not None
        else None,
        "units": dict(zip(DIMS, UNITS, strict=True)),
    }
    t = lambda x: torch.as_tensor(x, dtype=torch.float64)  # noqa: E731
    n_old = size - len(x_gp)
    if n_old > 0:
        e = _gp_step_errors(m, gp, t(obs[:n_old]), t(act[:n_old]), t(nxt[:n_old]))
        out["heldout_buffer"] = _calibration(e)
    out["train_set"] = _calibration(_gp_step_errors(m, gp, t(obs[n_old:]), t(act[n_old:]), t(nxt[n_old:])))
    # the final evaluation's episodes, replayed
    ev = cfg.eval
    params = OmegaConf.to_container(ev.condition_params, resolve=True).get("angular_error") or {}
    settings = {"novel_seed": int(ev.novel_seed)}
    specs = make_episode_specs("angular_error", env=env, run_seed=int(cfg.seed), **{**settings, **params})
    recorded: dict[int, dict[str, Any]] = {}
    res_path = job_dir / "results.json"
    if res_path.exists():
        for r in json.loads(res_path.read_text())["episodes"]:
            if r["stage"] == "eval" and r["condition"] == "angular_error":
                recorded[int(r["episode"])] = r
    picked, seen = [], Counter()
    for spec in specs:
        g = spec.description.get("group")
        if seen[g] < per_angle:
            seen[g] += 1
            picked.append(spec)
    if recorded:  # Fig. 8's episode: the recorded success with the most steps, else the longest episode
        ok = [r for r in recorded.values() if r["success"]]
        best = max(ok or list(recorded.values()), key=lambda r: (r["n_steps"], -int(r["episode"])))
        if all(int(sp.episode) != int(best["episode"]) for sp in picked):
            picked.append(specs[int(best["episode"])])
    episodes, pooled, first_state = [], [], None
    for spec in picked:
        ep = _replay(agent, env, spec)
        if first_state is None:
            first_state = ep["states"][0]
        T = len(ep["actions"])
        rec = recorded.get(int(spec.episode))
        if rec is not None and (rec["n_steps"] != T or bool(rec["success"]) != ep["success"]):
            raise RuntimeError(
                f"replay of evaluation episode {spec.episode} ({spec.description.get('group')}) gave "
                f"{T} steps / success {ep['success']}, the record says {rec['n_steps']} / {rec['success']}"
            )
        s, a = t(ep["states"][:-1]), t(ep["actions"])
        s1 = t(ep["states"][1:])
        e = _gp_step_errors(m, gp, s, a, s1)
        pooled.append(e)
        ol = _open_loop(m, gp, s[:1], a[:, None, :])[:, 0]  # (T, 7)
        succ, fail = m.reward_fn.terminal(ol)
        ends = torch.nonzero(succ | fail).flatten()
        ol_end = None
        if len(ends):
            k = int(ends[0])
            ol_end = {"step": k + 1, "outcome": "success" if bool(succ[k]) else "force"}
        episodes.append(
            {
                "episode": int(spec.episode),
                "group": spec.description.get("group"),
                "n_steps": T,
                "success": ep["success"],
                "failure_reason": ep["failure_reason"],
                "matches_record": rec is not None,
                "real": _r(ep["states"] * TO_UNITS, 5),
                "one_step": _r(
                    np.concatenate([ep["states"][:1], s1.numpy() + (e["err"] / TO_UNITS)]) * TO_UNITS, 5
                ),
                "one_step_sd": _r(np.concatenate([np.zeros((1, 7)), e["sd_noisy"]]), 5),
                "actions": _r(ep["actions"], 4),
                "open_loop_terminates": ol_end,
                "open_loop": _r(np.concatenate([ep["states"][:1], ol.numpy()]) * TO_UNITS, 5),
            }
        )
    env.close()
    # the actor at the first replayed start (the quick-run read-out: alpha, the start action, the
    # actor-loss gradient w.r.t. the Gaussian's mean split into the entropy and the Q term)
    assert first_state is not None
    s0 = m.sb3_observation(torch.as_tensor(first_state, dtype=torch.float64)[None])
    g_ent, g_q = _actor_pull(m, s0)
    with torch.no_grad():
        a0 = m.actor(s0.to(torch.float32), deterministic=True)
        q0 = torch.min(torch.cat(m.critic(s0.to(torch.float32), a0), 1), 1).values.item()
    out["actor_at_start"] = {
        "episode": episodes[0]["episode"],
        "start_action": _r(m.policy.unscale_action(a0.numpy())[0], 3),
        "q_start": _r(q0),
        "start_grad_entropy_term": _r(g_ent, 5),
        "start_grad_q_term": _r(g_q, 5),
        "start_grad_ratio_q_to_entropy": _r(np.linalg.norm(g_q) / max(np.linalg.norm(g_ent), 1e-12), 4),
    }
    if pooled:
        out["heldout_eval_episodes"] = _calibration(
            {k: np.concatenate([p[k] for p in pooled]) for k in pooled[0]}
        )
    ok = [e for e in episodes if e["success"]]
    shown = max(ok or episodes, key=lambda e: (e["n_steps"], -e["episode"]))
    out["fig8_episode"] = shown["episode"]
    out["eval_episodes"] = episodes
    if fig_path is not None:
        _plot_fig8(
            shown,
            fig_path,
            title=f"{job_dir.parent.name} {job_dir.name}, GP after {len(agent.records)} episodes",
        )
        out["figure"] = str(fig_path)
    return out


def _plot_fig8(ep: dict[str, Any], path: Path, title: str) -> None:
    """Seed 003 Fig. 8 style: per state dimension the real states, the GP's one-step prediction (band:
    +- 2 predictive sd, noise included) and its open-loop prediction under the executed actions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    real, one, sd, ol = (np.asarray(ep[k]) for k in ("real", "one_step", "one_step_sd", "open_loop"))
    steps = np.arange(len(real))
    fig, axes = plt.subplots(len(DIMS), 1, figsize=(7, 12), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(steps, real[:, i], "k.-", label="real")
        ax.plot(steps[1:], one[1:, i], "C0.-", label="GP one step")
        ax.fill_between(
            steps[1:], one[1:, i] - 2 * sd[1:, i], one[1:, i] + 2 * sd[1:, i], color="C0", alpha=0.2
        )
        ax.plot(steps, ol[:, i], "C3--", label="GP open loop")
        end = ep.get("open_loop_terminates")
        if end is not None:
            ax.axvline(end["step"], color="C3", lw=0.8, ls=":", label=f"open loop ends ({end['outcome']})")
        ax.set_ylabel(f"{DIMS[i]} [{UNITS[i]}]")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("policy step")
    outcome = "success" if ep["success"] else ep["failure_reason"]
    fig.suptitle(
        f"{title}\nevaluation episode {ep['episode']} ({ep['group']}, {outcome}, {ep['n_steps']} steps)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------ summary
def summary(directory: Path) -> dict[str, Any]:
    """Per run and round: actor drift, Q / targets, termination rates, evaluation; GP error pooled."""
    out: dict[str, Any] = {}
    for f in sorted(directory.glob("train_*.json")):
        d = json.loads(f.read_text())
        rounds = []
        gp_err: list[np.ndarray] = []
        gp_base: list[np.ndarray] = []
        gp4: list[np.ndarray] = []
        gp4_base: list[np.ndarray] = []
        caught = [0, 0]
        for r in d["rows"]:
            if "targets" not in r:
                continue
            t, im, ac = r["targets"], r["imagined"], r["actor"]
            bl = t["by_label"]
            a0 = np.asarray(ac["start_action"])
            rounds.append(
                {
                    "episode": r["episode"],
                    "updates_real": r["n_updates"],
                    "updates_all": r["n_updates"] + r["n_imagined"],
                    "alpha": ac["alpha"],
                    "start_action": ac["start_action"],
                    "start_fxy": _r(np.linalg.norm(a0[:2]), 3),
                    "start_grad_ratio_q_to_entropy": ac.get("start_grad_ratio_q_to_entropy"),
                    "buffer_fxy_mean": ac["buffer_fxy_mean"],
                    "q_buffer": t["q_buffer_mean"],
                    "y0": t["y0_mean"],
                    "ylam": t["ylam_mean"],
                    "q_env_exit": bl.get("env_exit", {}).get("q"),
                    "target_env_exit": bl.get("env_exit", {}).get("y0"),
                    "q_other": bl.get("other", {}).get("q"),
                    "virtual_done_rate": im["virtual_done_rate"],
                    "real_done_rate": im["real_termination_rate_per_step"]["all_terminal"],
                    "critic_loss_real": r["losses"]["critic_loss"],
                    "eval": [e["outcome"] for e in r.get("eval", [])],
                }
            )
            g = r.get("gp_heldout")
            if g is not None:
                w = g["n"]
                gp_err.append(np.asarray(g["rmse_1step"]) ** 2 * w)
                gp_base.append(np.asarray(g["rmse_nochange"]) ** 2 * w)
                if "rmse_4step" in g:
                    w4 = g["n_4step"]
                    gp4.append(np.asarray(g["rmse_4step"]) ** 2 * w4)
                    gp4_base.append(np.asarray(g["rmse_4step_nochange"]) ** 2 * w4)
            rw = r.get("reward")
            if rw is not None:  # the last round's GP on the whole buffer (the previous rounds' overlap)
                lab = rw["model_termination_by_real_label"].get("terminal", {"n": 0, "model_terminates": 0})
                caught = [lab["model_terminates"], lab["n"]]
        res: dict[str, Any] = {"acceleration": d["acceleration"], "sac": d["sac_overrides"], "rounds": rounds}

        def ratio(err: list[np.ndarray], base: list[np.ndarray]) -> dict[str, float | None]:
            e, b0 = np.sum(err, 0), np.sum(base, 0)  # None where the real state never changed
            return {
                k: (_r(np.sqrt(x / y), 3) if y > 0 else None) for k, x, y in zip(DIMS, e, b0, strict=True)
            }

        if gp_err:
            res["gp_heldout_1step_rmse_ratio_to_nochange"] = ratio(gp_err, gp_base)
        if gp4:
            res["gp_heldout_4step_rmse_ratio_to_nochange"] = ratio(gp4, gp4_base)
        res["last_round_real_success_or_force_terminations_the_gp_predicts"] = caught
        out[f.stem] = res
        print(f.stem, d["acceleration"], d["sac_overrides"])
        for x in rounds:
            print(
                f"  ep {x['episode']:2d} upd {x['updates_all']:4d} a0 {x['start_action']} |fxy| "
                f"{x['start_fxy']:.2f} alpha {x['alpha']:.3f} ratio {x['start_grad_ratio_q_to_entropy']}"
                f" Q {x['q_buffer']:+.2f} Q_exit {x['q_env_exit']}"
                f" (y {x['target_env_exit']})"
                f" y0 {x['y0']:+.2f} ylam {x['ylam']:+.2f} done virt/real {x['virtual_done_rate']:.3f}/"
                f"{x['real_done_rate']:.3f} eval {x['eval']}"
            )
        for k in ("gp_heldout_1step_rmse_ratio_to_nochange", "gp_heldout_4step_rmse_ratio_to_nochange"):
            if k in res:
                print("  ", k, res[k])
        print("   last round: real success/force terminations the GP predicts:", caught)
    return out


def _parse_set(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for it in items:
        k, _, v = it.partition("=")
        if not _:
            raise ValueError(f"expected key=json_value, got {it!r}")
        out[k] = json.loads(v)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--episodes", type=int, default=12)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--set", nargs="*", default=[], help="SACConfig overrides key=json_value")
    t.add_argument("--accel", nargs="*", default=[], help="ModelAccelerationConfig overrides key=json_value")
    t.add_argument("--eval", type=int, default=3, help="deterministic evaluation episodes per round")
    t.add_argument("--out", type=Path, required=True)
    t.add_argument("--force", action="store_true", help="rerun even if --out exists")
    sm = sub.add_parser("summary", help="tables over the train_*.json files of a directory")
    sm.add_argument("directory", type=Path)
    sm.add_argument("--out", type=Path, default=None)
    q = sub.add_parser("quality", help="Fig. 8 and the GP's held-out RMSE / calibration of a sac_gp job")
    q.add_argument("job_dir", type=Path, help="the job's output folder (resolved_config.yaml, checkpoints/)")
    q.add_argument("--out", type=Path, required=True, help="the JSON to write")
    q.add_argument("--fig", type=Path, default=None, help="the Fig. 8 plot to write")
    q.add_argument("--per-angle", type=int, default=1, help="replayed evaluation episodes per angle")
    args = p.parse_args()
    if args.cmd == "quality":
        res = quality(args.job_dir, args.fig, args.per_angle)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=1))
        for k in ("train_set", "heldout_buffer", "heldout_eval_episodes"):
            if k in res:
                c = res[k]
                print(k, "n", c["n"], "ratio", c["rmse_ratio_to_nochange"])
                print(
                    "   within 1 / 2 sd (noise incl.)", c["within_1sd_with_noise"], c["within_2sd_with_noise"]
                )
        print("wrote", args.out)
        return
    if args.cmd == "summary":
        res = summary(args.directory)
        if args.out is not None:
            args.out.write_text(json.dumps(res, indent=1))
            print("wrote", args.out)
        return
    if args.out.exists() and not args.force:
        print(f"{args.out} exists (use --force to rerun)")
        return
    res = train(args.episodes, args.seed, _parse_set(args.set), _parse_set(args.accel), args.eval)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
