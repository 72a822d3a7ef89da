"""Why DDPG does or does not learn the snap-fit (seed 002, issue 16): the measurements behind the
README's DDPG section.

Two sub-commands, each writes one JSON (``--out``) and prints a summary:

``policies``
    Fixed / random / scripted policies from the training start distribution of
    ``lfd_torch/SnapFit-v0`` (env only, no learning), under the reward DDPG is trained on: the zero
    action, uniform random actions in the box, the OU action noise alone (the config's OU settings
    on a zero actor, i.e. what DDPG's early exploration adds), a held saturated action (one random
    corner of the box per episode: what a saturated actor does) and the scripted resolved-rate
    reference (:func:`~lfd_torch.sim.tasks.snap_fit.resolved_rate_action`, reads the true base pose).
    Per policy: outcomes, return, steps to the end per outcome, the joint that hit its torque range,
    the depth reached, the peak force.
``checkpoint CK``
    A DDPG checkpoint (``last.pt`` of :class:`~lfd_torch.rl.ddpg.DDPGAgent`) against its own replay
    buffer: the actor's actions on the buffer's states against the bounds (mean ``|a|`` and the share
    of components beyond 0.95 of the bound, per joint, in SB3's [-1, 1] scale), the buffer's actions
    likewise, the critic's ``Q(s, a)`` of the buffer actions and ``Q(s, mu(s))`` against the
    discounted returns the buffer's episodes actually got (eq. 3 with the config's gamma; the reward
    comes once, at the end), the actor's gradient norm and ``|dQ/da|`` at ``mu(s)``, the exploration
    state (sigma, measured distance, switch episode); and ``--episodes`` evaluation episodes of the
    unperturbed actor from the training start distribution with the actions it takes per step.

Run from the repository root with ``PYTHONPATH=$PWD``; one torch thread.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

from lfd_torch.sim.tasks import SnapFitEnv
from lfd_torch.sim.tasks.snap_fit import resolved_rate_action


def _failure_joint(info: dict[str, Any]) -> str | None:
    d = info.get("failure_detail") or ""
    return d.split(" ")[0] if info.get("failure_reason") == "joint_torque_limit" and d else None


def _episode(env: SnapFitEnv, act: Callable[[np.ndarray, int], np.ndarray], seed: int) -> dict[str, Any]:
    """One episode from the training start distribution; ``act(obs, step)`` -> action (env units)."""
    obs, info = env.reset(seed=seed)
    high = env.action_space.high
    steps, ret, sat = 0, 0.0, []
    done = False
    while not done:
        a = np.clip(act(obs, steps), env.action_space.low, high)
        sat.append(np.abs(a) / high)
        obs, r, term, trunc, info = env.step(a)
        ret += float(r)
        steps += 1
        done = term or trunc
    sat_a = np.asarray(sat)
    return {
        "success": bool(info["success"]),
        "failure_reason": info["failure_reason"] if not info["success"] else "success",
        "joint": _failure_joint(info),
        "steps": steps,
        "return": ret,
        "depth_mm": 1e3 * float(info["insertion_depth"]),
        "peak_force": float(info["max_force"]),
        "mean_abs_action_over_bound": float(sat_a.mean()),
    }


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    by: dict[str, list[int]] = defaultdict(list)
    for r in rows:
        by[r["failure_reason"]].append(r["steps"])
    return {
        "episodes": len(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "outcomes": dict(Counter(r["failure_reason"] for r in rows)),
        "steps_by_outcome": {k: [float(np.mean(v)), int(np.min(v)), int(np.max(v))] for k, v in by.items()},
        "torque_joint": dict(Counter(r["joint"] for r in rows if r["joint"])),
        "depth_mm_mean": float(np.mean([r["depth_mm"] for r in rows])),
        "peak_force_mean": float(np.mean([r["peak_force"] for r in rows])),
        "mean_abs_action_over_bound": float(np.mean([r["mean_abs_action_over_bound"] for r in rows])),
    }


def policies(n: int, seed0: int, ou_sigma: float, ou_theta: float, ou_dt: float) -> dict[str, Any]:
    """Env-only baselines (module docstring)."""
    env = SnapFitEnv()
    high = env.action_space.high
    rng = np.random.default_rng(seed0)
    ou = OrnsteinUhlenbeckActionNoise(np.zeros(7), np.full(7, ou_sigma), theta=ou_theta, dt=ou_dt)
    corner = {"s": np.ones(7)}

    def ou_act(obs: np.ndarray, k: int) -> np.ndarray:
        if k == 0:
            ou.reset()
        return np.clip(ou(), -1, 1) * high

    def sat_act(obs: np.ndarray, k: int) -> np.ndarray:
        if k == 0:
            corner["s"] = rng.choice([-1.0, 1.0], size=7)
        return corner["s"] * high

    pols: dict[str, Callable[[np.ndarray, int], np.ndarray]] = {
        "zero": lambda o, k: np.zeros(7),
        "uniform_random": lambda o, k: rng.uniform(-high, high),
        "ou_noise_only": ou_act,
        "held_saturated": sat_act,
        "resolved_rate": lambda o, k: resolved_rate_action(env, 0.002),
    }
    out: dict[str, Any] = {"n": n, "seed0": seed0, "ou": [ou_sigma, ou_theta, ou_dt], "policies": {}}
    for name, act in pols.items():
        t0 = time.perf_counter()
        rows = [_episode(env, act, seed0 + i) for i in range(n)]
        s = _summary(rows)
        s["wall_s"] = time.perf_counter() - t0
        out["policies"][name] = s
        print(name, json.dumps(s))
    env.close()
    return out


def _discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """Per transition (in buffer order, oldest first) the discounted return to its episode's end;
    NaN for the transitions of the episode still open at the buffer's end."""
    g = np.full(len(rewards), np.nan)
    acc = np.nan
    for i in range(len(rewards) - 1, -1, -1):
        if dones[i]:
            acc = 0.0
        acc = rewards[i] + gamma * acc if not dones[i] else rewards[i]
        g[i] = acc
    return g


def _steps_to_end(dones: np.ndarray) -> np.ndarray:
    """Per transition (buffer order) the steps to its episode's last transition (0 = the last);
    -1 for the episode still open at the buffer's end."""
    k = np.full(len(dones), -1)
    acc = -1
    for i in range(len(dones) - 1, -1, -1):
        acc = 0 if dones[i] else (acc + 1 if acc >= 0 else -1)
        k[i] = acc
    return k


def checkpoint(ck: Path, seed: int, episodes: int, seed0: int) -> dict[str, Any]:
    """The checkpoint's actor / critic against its replay buffer (module docstring)."""
    from lfd_torch.rl.checkpoint import load_checkpoint
    from lfd_torch.rl.ddpg import DDPGAgent

    st = load_checkpoint(ck)
    cfg = json.loads(st["agent"]["config"])
    keep = {k: v for k, v in cfg.items() if k not in ("log_dir", "checkpoint_dir")}
    keep.update(progress=False, resume=False, log_dir=None, checkpoint_dir=None)
    agent = DDPGAgent(keep, seed=seed)
    env = SnapFitEnv()
    agent.load_checkpoint(ck, env=env)
    m = agent.model
    assert m is not None
    rb = m.replay_buffer
    n = rb.buffer_size if rb.full else rb.pos
    order = np.r_[rb.pos : rb.buffer_size, 0 : rb.pos] if rb.full else np.arange(n)
    obs = torch.as_tensor(rb.observations[order, 0], dtype=torch.float32)
    act = torch.as_tensor(rb.actions[order, 0], dtype=torch.float32)
    rew = rb.rewards[order, 0].astype(float)
    done = rb.dones[order, 0].astype(bool)
    g = _discounted_returns(rew, done, float(cfg["gamma"]))
    ok = np.isfinite(g)
    with torch.no_grad():
        mu = m.actor(obs)
        q_buf = m.critic.q1_forward(obs, act).squeeze(-1).numpy()
        q_mu = m.critic.q1_forward(obs, mu).squeeze(-1).numpy()
    mu_np, act_np = mu.numpy(), act.numpy()
    recent = slice(max(0, n - 2000), n)
    # actor gradient (what one update would use), on a batch of the most recent transitions
    m.actor.zero_grad()
    ob = obs[recent][-256:]
    a_req = m.actor(ob)
    a_leaf = a_req.detach().requires_grad_(True)
    dqda = torch.autograd.grad(m.critic.q1_forward(ob, a_leaf).sum(), a_leaf)[0]
    loss = -m.critic.q1_forward(ob, a_req).mean()
    loss.backward()
    gnorm = float(torch.sqrt(sum((p.grad**2).sum() for p in m.actor.parameters() if p.grad is not None)))
    m.actor.zero_grad()
    term_r = rew[done]
    k_end = _steps_to_end(done)
    by_k = {}
    for lo, hi in ((0, 0), (1, 1), (2, 3), (4, 7), (8, 19)):
        sel = ok & (k_end >= lo) & (k_end <= hi)
        if sel.any():
            by_k[f"{lo}-{hi}"] = {
                "n": int(sel.sum()),
                "return": float(g[sel].mean()),
                "q_buffer": float(q_buf[sel].mean()),
                "q_actor": float(q_mu[sel].mean()),
            }
    out: dict[str, Any] = {
        "checkpoint": str(ck),
        "num_timesteps": int(m.num_timesteps),
        "episodes": len(agent.records),
        "buffer_transitions": int(n),
        "switch_episode": m.switch_episode,
        "exploration": m.exploration,
        "sigma": None if m.parameter_noise is None else m.parameter_noise.sigma,
        "last_distance": None if m.parameter_noise is None else m.parameter_noise.last_distance,
        "actor_abs_action_mean_per_joint": np.abs(mu_np).mean(0).round(3).tolist(),
        "actor_share_beyond_0.95_per_joint": (np.abs(mu_np) > 0.95).mean(0).round(3).tolist(),
        "actor_abs_action_mean_recent_2000": float(np.abs(mu_np[recent]).mean()),
        "actor_share_beyond_0.95_recent_2000": float((np.abs(mu_np[recent]) > 0.95).mean()),
        "buffer_abs_action_mean_per_joint": np.abs(act_np).mean(0).round(3).tolist(),
        "buffer_share_beyond_0.95": float((np.abs(act_np) > 0.95).mean()),
        "terminal_rewards": {
            "n": int(done.sum()),
            "mean": float(term_r.mean()),
            "successes": int((term_r > 0).sum()),
        },
        "return_mean": float(g[ok].mean()),
        "q_buffer_actions_mean": float(q_buf[ok].mean()),
        "q_actor_actions_mean": float(q_mu[ok].mean()),
        "q_minus_return_mean": float((q_buf[ok] - g[ok]).mean()),
        "q_minus_return_rms": float(np.sqrt(((q_buf[ok] - g[ok]) ** 2).mean())),
        "q_return_corr": float(np.corrcoef(q_buf[ok], g[ok])[0, 1]),
        "by_steps_to_end": by_k,
        "recent_2000": {
            "return_mean": float(np.nanmean(g[recent])),
            "q_buffer_actions_mean": float(q_buf[recent].mean()),
            "q_actor_actions_mean": float(q_mu[recent].mean()),
        },
        "actor_grad_norm": gnorm,
        "dq_da_abs_mean": float(dqda.abs().mean()),
        "dq_da_per_joint": dqda.abs().mean(0).numpy().round(5).tolist(),
    }
    if episodes:
        rows = []
        for i in range(episodes):
            acts: list[list[float]] = []

            def pol(o: np.ndarray, k: int, acts: list[list[float]] = acts) -> np.ndarray:
                a = agent.act_on(env, o)
                acts.append((a / env.action_space.high).round(3).tolist())
                return a

            r = _episode(env, pol, seed0 + i)
            r["actions_over_bound"] = acts
            rows.append(r)
        out["eval"] = _summary(rows)
        out["eval_first_episode_actions_over_bound"] = rows[0]["actions_over_bound"]
    env.close()
    print(
        json.dumps({k: v for k, v in out.items() if k != "eval_first_episode_actions_over_bound"}, indent=1)
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("policies")
    p.add_argument("--n", type=int, default=30)
    p.add_argument("--seed0", type=int, default=50_000)
    p.add_argument("--ou", type=float, nargs=3, default=(0.3, 0.15, 0.05), metavar=("SIGMA", "THETA", "DT"))
    p.add_argument("--out", type=Path, required=True)
    c = sub.add_parser("checkpoint")
    c.add_argument("ck", type=Path)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--episodes", type=int, default=10)
    c.add_argument("--seed0", type=int, default=60_000)
    c.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    if a.cmd == "policies":
        res = policies(a.n, a.seed0, *a.ou)
    else:
        res = checkpoint(a.ck, a.seed, a.episodes, a.seed0)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
