"""Why SAC does not converge on the seed 003 peg-in-hole: the measurements behind the README's note.

Three sub-commands, each writes one JSON (``--out``) and prints a summary:

``records RESULTS_DIR``
    From a finished study's ``results.json`` files (e.g. ``results/sac_peg``): training outcomes per
    seed, returns per outcome, steps to the end per outcome, the return decomposition implied by
    eq. 8-9, the impedance baseline's evaluation returns per angle, and the loss / entropy-coefficient
    rounds SAC logged.
``envelope``
    Fixed and random policies from the training start distribution (env only, no learning): per step
    the reward terms of eq. 8-9 (``-1/N_max``, ``delta p_z / H``, ``r_end``), the start depth, how
    many steps each policy needs to reach the safety envelope and which bound it hits.
``train``
    An instrumented SAC run (Table 1 settings or ``--set key=value`` overrides of
    :class:`~lfd_torch.rl.sac.SACConfig`): after every episode's updates, on the whole replay buffer,
    the entropy coefficient alpha, the mean ``log pi`` of the policy, the per-step soft bonus
    ``-alpha log pi`` against the per-step env reward, Q of the buffer actions and of the policy's
    actions against the achievable returns, the deterministic actor's action at the start state
    (env units), and the buffer's terminal / time-limit counts (SB3 must store a time limit as
    ``timeout``, not as terminal).

Run from the repository root with ``PYTHONPATH=$PWD``; one torch thread.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfd_torch.eval.method import Budget
from lfd_torch.rl.sac import SACAgent
from lfd_torch.sim.tasks import PegInHoleEnv

N_MAX = 60
H = 0.030


def _outcome(e: dict[str, Any]) -> str:
    if e["success"]:
        return "success"
    if e["failure_reason"] == "left_workspace":
        return "left_workspace:" + e["extras"].get("failure_detail", "").split(" ")[1]
    return e["failure_reason"]


# ---------------------------------------------------------------------------------------- records
def records(results_dir: Path) -> dict[str, Any]:
    """Summaries of a study's ``results.json`` files (see the module docstring)."""
    out: dict[str, Any] = {"sac": {}, "impedance": {}}
    pooled: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for f in sorted(results_dir.glob("*/seed_*/results.json")):
        d = json.loads(f.read_text())
        method, seed = d["method"], int(d["seed"])
        eps = d["episodes"]
        train = [e for e in eps if e["stage"] == "train"]
        final = [e for e in eps if e["stage"] == "eval" and not e["condition"].endswith("@training")]
        s: dict[str, Any] = {}
        if train:
            s["train_outcomes"] = dict(Counter(_outcome(e) for e in train))
            s["train_outcome_string"] = "".join(
                "S" if e["success"] else e["failure_reason"][0].upper() for e in train
            )
            for e in train:
                pooled[_outcome(e)].append(e)
            u = d["extensions"]["method"]["sac_update_rounds"]
            s["rounds"] = {k: [round(x, 4) for x in u[k]] for k in ("ent_coef", "critic_loss", "actor_loss")}
        by_angle: dict[str, list[float]] = defaultdict(list)
        for e in final:
            by_angle[e["extras"]["group"]].append(e["return"])
        s["final_return_by_angle"] = {g: float(np.mean(v)) for g, v in sorted(by_angle.items())}
        s["final_success_by_angle"] = {
            g: float(np.mean([e["success"] for e in final if e["extras"]["group"] == g])) for g in by_angle
        }
        out[method][seed] = s
    summary = {}
    for k, v in sorted(pooled.items()):
        ret = np.array([e["return"] for e in v])
        n = np.array([e["n_steps"] for e in v])
        depth = np.array([e["metrics"]["final_depth"] for e in v])
        r_end = 1.0 if k == "success" else (0.0 if k == "timeout" else -1.0)
        # eq. 8 summed: return = -n / N_max + (p_z(end) - p_z(0)) / H + r_end, p_z(0) = 0
        dz = ret - (-n / N_MAX) - r_end
        summary[k] = {
            "n": len(v),
            "return_mean": float(ret.mean()),
            "steps_median": float(np.median(n)),
            "steps_p10_p90": [float(x) for x in np.percentile(n, [10, 90])],
            "step_penalty_sum_mean": float((-n / N_MAX).mean()),
            "depth_term_sum_mean": float(dz.mean()),
            "r_end": r_end,
            "final_depth_mm_median": float(np.median(depth) * 1e3),
        }
    out["sac_train_pooled_by_outcome"] = summary
    return out


# ---------------------------------------------------------------------------------------- envelope
POLICIES: dict[str, Any] = {
    "uniform": None,  # SB3's warm-up: uniform in the action box
    "press": [0.0, 0.0, 25.0, 0.0, 0.0],  # pure impedance
    "press_fx5": [5.0, 0.0, 25.0, 0.0, 0.0],
    "press_my0.5": [0.0, 0.0, 25.0, 0.0, 0.5],
    "press_my0.2": [0.0, 0.0, 25.0, 0.0, 0.2],
    "corner": [5.0, 5.0, 30.0, 0.5, 0.5],
}


def commanded_margins(env: PegInHoleEnv) -> tuple[float, float, float]:
    """Commanded tip offset from the hole axis [mm], commanded tilt [deg], commanded tip height above
    the bore top [mm] (the envelope's coordinates, :meth:`PegInHoleEnv.envelope_coordinates`)."""
    pos, quat = env.driver.admittance.commanded_pose
    lat, tilt, h = env.envelope_coordinates(pos, quat)
    return lat * 1e3, tilt, h * 1e3


def envelope(episodes: int, seed: int, keep_steps: bool = False) -> dict[str, Any]:
    """Fixed / random policies from the training start distribution (see the module docstring);
    ``keep_steps`` keeps every step's reward terms and commanded envelope coordinates in the output."""
    env = PegInHoleEnv(force_limit=70.0, action_mode="force", observation_mode="hole_state")
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {}
    try:
        for name, a_fixed in POLICIES.items():
            eps = []
            for k in range(episodes):
                obs, info = env.reset(seed=seed * 1000 + k)
                start_depth = float(info["insertion_depth"])
                steps = []
                done = False
                while not done:
                    a = (
                        rng.uniform(env.action_space.low, env.action_space.high)
                        if a_fixed is None
                        else np.asarray(a_fixed, float)
                    )
                    obs, r, term, trunc, info = env.step(a)
                    dp = float(obs[6])
                    step_pen = -1.0 / env.n_max
                    depth_term = dp / env.goal_depth
                    lat, tilt, h = commanded_margins(env)
                    steps.append(
                        {
                            "r": float(r),
                            "step_penalty": step_pen,
                            "depth_term": depth_term,
                            "r_end": float(r - step_pen - depth_term),
                            "depth_mm": float(info["insertion_depth"]) * 1e3,
                            "cmd_lateral_mm": lat,
                            "cmd_tilt_deg": tilt,
                            "cmd_height_mm": h,
                        }
                    )
                    done = term or trunc
                reason = "success" if info["success"] else str(info["failure_reason"])
                if reason == "left_workspace":
                    reason += ":" + str(info.get("failure_detail", "")).split(" ")[1]
                eps.append(
                    {
                        "initial_error": dict(env.initial_error),
                        "start_depth_mm": start_depth * 1e3,
                        "n_steps": len(steps),
                        "outcome": reason,
                        "return": float(sum(s["r"] for s in steps)),
                        "step_penalty_sum": float(sum(s["step_penalty"] for s in steps)),
                        "depth_term_sum": float(sum(s["depth_term"] for s in steps)),
                        "r_end": float(steps[-1]["r_end"]),
                        "max_cmd_tilt_deg": float(max(s["cmd_tilt_deg"] for s in steps)),
                        "max_cmd_lateral_mm": float(max(s["cmd_lateral_mm"] for s in steps)),
                        "final_depth_mm": float(steps[-1]["depth_mm"]),
                        **({"steps": steps} if keep_steps else {}),
                    }
                )
            n = np.array([e["n_steps"] for e in eps])
            out[name] = {
                "action": a_fixed,
                "outcomes": dict(Counter(e["outcome"] for e in eps)),
                "steps_median": float(np.median(n)),
                "steps_min_max": [int(n.min()), int(n.max())],
                "return_mean": float(np.mean([e["return"] for e in eps])),
                "start_depth_mm": [float(e["start_depth_mm"]) for e in eps],
                "episodes": eps,
            }
            print(
                f"{name:12s} outcomes {out[name]['outcomes']} steps median {np.median(n):.0f} "
                f"[{n.min()}, {n.max()}] return {out[name]['return_mean']:.3f}",
                flush=True,
            )
    finally:
        env.close()
    return out


# ---------------------------------------------------------------------------------------- train
def _buffer_diagnostics(agent: SACAgent, start_obs: np.ndarray) -> dict[str, float | list[float]]:
    """Critic / actor / entropy numbers on the whole replay buffer (after an episode's updates)."""
    m = agent.model
    assert m is not None
    rb = m.replay_buffer
    n = rb.buffer_size if rb.full else rb.pos
    obs = torch.as_tensor(rb.observations[:n, 0], dtype=torch.float32)
    nxt = torch.as_tensor(rb.next_observations[:n, 0], dtype=torch.float32)
    act = torch.as_tensor(rb.actions[:n, 0], dtype=torch.float32)
    rew = torch.as_tensor(rb.rewards[:n, 0], dtype=torch.float32)
    dones = rb.dones[:n, 0]
    timeouts = rb.timeouts[:n, 0]
    alpha = float(torch.exp(m.log_ent_coef.detach()).item())
    with torch.no_grad():
        a_pi, logp = m.actor.action_log_prob(obs)
        q_buf = torch.min(torch.cat(m.critic(obs, act), dim=1), dim=1).values
        q_pi = torch.min(torch.cat(m.critic(obs, a_pi), dim=1), dim=1).values
        a_next, logp_next = m.actor.action_log_prob(nxt)
        q_next = torch.min(torch.cat(m.critic_target(nxt, a_next), dim=1), dim=1).values
        s0 = torch.as_tensor(start_obs[None], dtype=torch.float32)
        a0_scaled = m.actor(s0, deterministic=True)
        q0 = torch.min(torch.cat(m.critic(s0, a0_scaled), dim=1), dim=1).values
        mean_actions, log_std, _ = m.actor.get_action_dist_params(s0)
    a0 = m.policy.unscale_action(a0_scaled.numpy())[0]
    # what the critic sees of each state input: mean |dQ/ds_i| times the input's spread in the buffer
    o = obs.clone().requires_grad_(True)
    q = torch.min(torch.cat(m.critic(o, act), dim=1), dim=1).values
    (grad,) = torch.autograd.grad(q.sum(), o)
    sensitivity = (grad.abs().mean(0) * obs.std(0)).tolist()
    return {
        "buffer_n": int(n),
        "buffer_terminal": int(dones.sum()),
        "buffer_timeouts": int(timeouts.sum()),
        "buffer_terminal_not_timeout": int((dones * (1 - timeouts)).sum()),
        "alpha": alpha,
        "logp_mean": float(logp.mean()),
        "soft_bonus_per_step": float((-alpha * logp).mean()),
        "reward_per_step": float(rew.mean()),
        "q_buffer_mean": float(q_buf.mean()),
        "q_pi_mean": float(q_pi.mean()),
        "q_pi_max": float(q_pi.max()),
        "soft_next_term_mean": float((-alpha * logp_next).mean()),
        "q_next_mean": float(q_next.mean()),
        "q_start": float(q0.item()),
        "start_action": [float(x) for x in a0],
        "start_log_std": [float(x) for x in log_std[0]],
        "start_mean_preact": [float(x) for x in mean_actions[0]],
        "obs_std": [float(x) for x in obs.std(0)],
        "q_sensitivity": [float(x) for x in sensitivity],
        "q_spread": float(q_buf.std()),
    }


def train(episodes: int, seed: int, overrides: dict[str, Any]) -> dict[str, Any]:
    """Instrumented SAC run (see the module docstring)."""
    torch.set_num_threads(1)
    probe = PegInHoleEnv(force_limit=70.0)
    start_obs, _ = probe.reset(seed=0)
    probe.close()
    cfg = {"progress": False, "log_dir": None, "checkpoint_dir": None, "eval_every": 1, **overrides}
    agent = SACAgent(cfg, seed=seed)
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def hook(a: SACAgent, n_done: int) -> None:
        rec = a.records[-1]
        row: dict[str, Any] = {
            "episode": n_done - 1,
            "outcome": _outcome(rec.as_dict()),
            "return": rec.episode_return,
            "n_steps": rec.n_steps,
            "n_updates": int(a.model._n_updates),
            "wall_s": time.perf_counter() - t0,
        }
        if a.model._n_updates > 0:
            row.update(_buffer_diagnostics(a, start_obs))
        rows.append(row)
        print(
            f"ep {row['episode']:3d} {row['outcome']:26s} n {row['n_steps']:2d} R {row['return']:+.2f}"
            + (
                f" alpha {row['alpha']:.3f} logp {row['logp_mean']:+.2f}"
                f" bonus {row['soft_bonus_per_step']:+.3f}"
                f" r {row['reward_per_step']:+.3f} Q0 {row['q_start']:+.2f} Qpi {row['q_pi_mean']:+.2f}"
                f" a0 {np.round(row['start_action'], 2).tolist()} term {row['buffer_terminal_not_timeout']}"
                f" tout {row['buffer_timeouts']} dQ {np.round(row['q_sensitivity'], 2).tolist()}"
                if "alpha" in row
                else ""
            ),
            flush=True,
        )

    agent.evaluation_hook = hook
    agent.learn(lambda: PegInHoleEnv(force_limit=70.0), None, Budget(episodes=episodes))
    return {
        "config": agent.config.__dict__ | {"hidden_sizes": list(agent.config.hidden_sizes)},
        "seed": seed,
        "start_obs": start_obs.tolist(),
        "rows": rows,
    }


def _parse_set(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for it in items:
        k, _, v = it.partition("=")
        out[k] = json.loads(v)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("records")
    r.add_argument("results_dir", type=Path)
    e = sub.add_parser("envelope")
    e.add_argument("--episodes", type=int, default=10)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--keep-steps", action="store_true", help="every step's terms in the JSON")
    t = sub.add_parser("train")
    t.add_argument("--episodes", type=int, default=40)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--set", nargs="*", default=[], help="SACConfig overrides key=json_value")
    for q in (r, e, t):
        q.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    if args.cmd == "records":
        res = records(args.results_dir)
        print(json.dumps(res["sac_train_pooled_by_outcome"], indent=1))
        for s, v in sorted(res["impedance"].items()):
            print("impedance seed", s, {g: round(x, 3) for g, x in v["final_return_by_angle"].items()})
        for s, v in sorted(res["sac"].items()):
            print("sac seed", s, {g: round(x, 3) for g, x in v["final_return_by_angle"].items()})
    elif args.cmd == "envelope":
        res = envelope(args.episodes, args.seed, args.keep_steps)
    else:
        res = train(args.episodes, args.seed, _parse_set(args.set))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=1, default=float))
        print("wrote", args.out)


if __name__ == "__main__":
    main()
