"""Learning curve and critic check of a DDPG-from-demonstrations run (issue 16; README, "DDPG from
demonstrations"): what the README's tables are made of.

From a run's ``episodes.partial.jsonl`` (or ``results.json``) and its checkpoint (``last.pt`` of
:class:`lfd_torch.rl.ddpg_demo.DDPGDemoAgent`), one JSON (``--out``):

* ``curve``: per ``--every`` training episodes the successes, mean return / steps, the outcomes and
  how many episodes used parameter noise;
* ``periodic`` / ``final``: the evaluation episodes per condition (and Table 1's position group);
* ``checkpoint``: the recorded demonstrations (episodes, successes, env steps, wall seconds), the
  switch episode, and the critic on the demonstration buffer: ``Q(s, a_demo)``, ``Q(s, mu(s))``, the
  Q-filter's pass rate ``P[Q(s, a_demo) > Q(s, mu(s))]``, the squared distance ``||mu(s) -
  a_demo||^2`` ([-1, 1] scale) and the discounted return the demonstrations realised; likewise
  ``Q(s, a)`` / ``Q(s, mu(s))`` on the agent's FIFO buffer;
* ``rollouts`` (``--rollouts N``): the unperturbed actor and the teacher from the same N starts of the
  training distribution: the cover's depth below the wall tops after each step [mm], the outcome,
  and the mean ``|a|`` over the bound per step.

    PYTHONPATH=$PWD python experiments/ddpg_demo_summary.py RUN_DIR --out summary.json
"""

from __future__ import annotations

import argparse
import json
import logging
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch


def _records(run: Path) -> list[dict[str, Any]]:
    res = run / "results.json"
    if res.exists():
        return list(json.loads(res.read_text())["episodes"])
    return [json.loads(line)["record"] for line in (run / "episodes.partial.jsonl").open()]


def _outcome(r: dict[str, Any]) -> str:
    return "success" if r["success"] else str(r["failure_reason"])


def _block(rs: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "episodes": len(rs),
        "successes": int(sum(r["success"] for r in rs)),
        "mean_return": float(np.mean([r["return"] for r in rs])),
        "mean_steps": float(np.mean([r["n_steps"] for r in rs])),
        "outcomes": dict(Counter(_outcome(r) for r in rs)),
    }


def _discounted(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    g, acc = np.zeros(len(rewards)), 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] if dones[i] else rewards[i] + gamma * acc
        g[i] = acc
    return g


def checkpoint_summary(ck: Path) -> dict[str, Any]:
    """The demonstrations and the critic on the demonstration / agent buffers (module docstring)."""
    from lfd_torch.rl.checkpoint import load_checkpoint
    from lfd_torch.rl.ddpg_demo import DDPGDemoAgent
    from lfd_torch.sim.tasks import SnapFitEnv

    st = load_checkpoint(ck)
    cfg = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(st["agent"]["config"]).items()}
    cfg.update(progress=False, log_dir=None, checkpoint_dir=None)
    ag = DDPGDemoAgent(cfg, seed=int(st["agent"]["seed"]))
    ag.load_checkpoint(ck, env=SnapFitEnv())
    m = ag.model
    assert m is not None and m.demo_buffer is not None
    out: dict[str, Any] = {
        "episodes_trained": len(ag.records),
        "demonstrations": ag.demo_stats,
        "switch_episode": m.switch_episode,
        "sigma": None if m.parameter_noise is None else m.parameter_noise.sigma,
    }
    for name, buf in (("demo_buffer", m.demo_buffer), ("agent_buffer", m.replay_buffer)):
        n = buf.size()
        x = torch.as_tensor(buf.observations[:n, 0], dtype=torch.float32)
        a = torch.as_tensor(buf.actions[:n, 0], dtype=torch.float32)
        with torch.no_grad():
            mu = m.actor(x)
            qa, qm = m.critic.q1_forward(x, a)[:, 0], m.critic.q1_forward(x, mu)[:, 0]
        g = _discounted(buf.rewards[:n, 0], buf.dones[:n, 0], ag.config.gamma)
        out[name] = {
            "transitions": int(n),
            "q_buffer_action": float(qa.mean()),
            "q_actor": float(qm.mean()),
            "q_filter_pass": float((qa > qm).float().mean()),
            "bc_distance": float(((mu - a) ** 2).sum(1).mean()),
            "realised_return": float(g.mean()),
            "positive_rewards": int((buf.rewards[:n, 0] > 0).sum()),
        }
    return out


def rollouts(ck: Path, n: int, seed0: int = 555_000) -> dict[str, Any]:
    """The actor against the teacher from the same ``n`` starts (module docstring)."""
    from lfd_torch.rl.checkpoint import load_checkpoint
    from lfd_torch.rl.ddpg_demo import DDPGDemoAgent
    from lfd_torch.sim.tasks import SnapFitEnv
    from lfd_torch.sim.tasks.snap_fit import resolved_rate_action

    st = load_checkpoint(ck)
    cfg = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(st["agent"]["config"]).items()}
    cfg.update(progress=False, log_dir=None, checkpoint_dir=None)
    ag = DDPGDemoAgent(cfg, seed=int(st["agent"]["seed"]))
    ag.load_checkpoint(ck, env=SnapFitEnv())
    env = SnapFitEnv()
    high = env.action_space.high
    out: dict[str, Any] = {}
    for name in ("actor", "teacher"):
        rows = []
        for i in range(n):
            obs, _ = env.reset(seed=seed0 + i)
            done, depth, act = False, [], []
            while not done:
                if name == "actor":
                    a = ag.act_on(env, obs)
                else:
                    a = np.clip(resolved_rate_action(env, cfg.get("demo_down", 0.002)), -high, high)
                act.append(float(np.mean(np.abs(a) / high)))
                obs, _, term, trunc, info = env.step(a)
                depth.append(1e3 * float(info["insertion_depth"]))
                done = term or trunc
            outcome = "success" if info["success"] else info["failure_reason"]
            rows.append(
                {"outcome": outcome, "depth_mm": depth, "mean_abs_action_over_bound": float(np.mean(act))}
            )
        steps = max(len(r["depth_mm"]) for r in rows)
        out[name] = {
            "outcomes": dict(Counter(r["outcome"] for r in rows)),
            "mean_depth_mm_after_step": [
                float(np.mean([r["depth_mm"][min(k, len(r["depth_mm"]) - 1)] for r in rows]))
                for k in range(steps)
            ],
            "mean_abs_action_over_bound": float(np.mean([r["mean_abs_action_over_bound"] for r in rows])),
            "rows": rows,
        }
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="the run folder (episodes.partial.jsonl or results.json)")
    ap.add_argument("--checkpoint", type=Path, default=None, help="default: RUN/checkpoints/last.pt")
    ap.add_argument("--every", type=int, default=50)
    ap.add_argument("--rollouts", type=int, default=0, help="actor vs teacher from N starts (0: none)")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    logging.disable(logging.WARNING)
    torch.set_num_threads(1)
    recs = _records(a.run)
    train = sorted((r for r in recs if r["stage"] == "train"), key=lambda r: r["episode"])
    curve = []
    for i in range(0, len(train), a.every):
        rs = train[i : i + a.every]
        curve.append(
            {
                "first": i,
                **_block(rs),
                "param_noise": int(sum(r["metrics"].get("param_noise", 0) for r in rs)),
            }
        )
    periodic: dict[int, list[dict[str, Any]]] = defaultdict(list)
    final: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in recs:
        if r["stage"] == "train":
            continue
        if r["condition"].endswith("@training"):
            periodic[int(r["extras"]["train_episodes"])].append(r)
        else:
            key = r["condition"] + (f" / {r['extras']['group']}" if "group" in r.get("extras", {}) else "")
            final[key].append(r)
    out = {
        "run": str(a.run),
        "curve": curve,
        "periodic": {k: _block(v) for k, v in sorted(periodic.items())},
        "final": {k: _block(v) for k, v in sorted(final.items())},
    }
    ck = a.checkpoint or a.run / "checkpoints" / "last.pt"
    if ck.exists():
        out["checkpoint"] = checkpoint_summary(ck)
        if a.rollouts > 0:
            out["rollouts"] = rollouts(ck, a.rollouts)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1))
    for c in curve:
        print(c)
    short = {k: v for k, v in out.items() if k not in ("curve", "rollouts")}
    for k, v in out.get("rollouts", {}).items():
        short[f"rollouts_{k}"] = {kk: vv for kk, vv in v.items() if kk != "rows"}
    print(json.dumps(short, indent=1))


if __name__ == "__main__":
    main()
