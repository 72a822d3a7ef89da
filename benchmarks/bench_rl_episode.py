"""Where the wall time of an RL training episode goes: stable-baselines3 SAC on lfd_torch/PegInHole-v0.

Seed 003 Table 1 settings: batch 64, learning rate 3e-4, tau 0.005, replay buffer 3000, two hidden
layers of 32, gamma 0.99, entropy target -7, 50 gradient steps after each episode
(``train_freq=(1, "episode")``, ``gradient_steps=50``), ``learning_starts=0``. After every training
episode one deterministic evaluation episode on a second env; SB3's logger writes a CSV and stdout
record at the end of each episode. Per episode the split is:

* ``env``: ``reset`` + ``step`` of the training env (simulation, controller, monitor, observations);
* ``gradient updates``: ``SAC.train`` (50 updates of actor, critics, temperature);
* ``evaluation``: the evaluation episode (its env steps and policy queries);
* ``logging``: ``Logger.dump``;
* ``other``: the rest (policy queries for actions, replay buffer, SB3's loop).

Run on two versions of the code back to back (``PYTHONPATH`` picks the version) and compare the
shares and the env time per training episode. One torch thread.

Run: ``python benchmarks/bench_rl_episode.py [--episodes 4] [--seed 0]``.

Versions back to back: ``python benchmarks/bench_rl_episode.py --compare DIR_A DIR_B [--pairs 2]``
runs this script once per version (``PYTHONPATH=DIR``, a checkout of that version, e.g. from
``git worktree add``), alternating A, B, A, B, ... from one driver process, and prints one table row per
run (the same columns as a single run's summary).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import logging
import os
import pstats
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
logging.disable(logging.WARNING)  # failed episodes log a warning each

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402


class TimedEnv(gym.Wrapper):
    """Accumulates the wall time of ``reset`` and ``step`` in ``seconds``, the process CPU time in
    ``cpu``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.seconds = 0.0
        self.cpu = 0.0

    def reset(self, **kwargs):
        t, c = time.perf_counter(), time.process_time()
        out = self.env.reset(**kwargs)
        self.seconds += time.perf_counter() - t
        self.cpu += time.process_time() - c
        return out

    def step(self, action):
        t, c = time.perf_counter(), time.process_time()
        out = self.env.step(action)
        self.seconds += time.perf_counter() - t
        self.cpu += time.process_time() - c
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="training episodes (the first is warm-up)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", type=int, default=0, help="print this many cProfile top entries")
    ap.add_argument(
        "--no-workspace",
        action="store_true",
        help="the peg env without its safety envelope (workspace=None): the episodes of the code "
        "before the envelope existed, for before / after comparisons",
    )
    ap.add_argument("--json", action="store_true", help="also print the summary as one JSON line")
    ap.add_argument("--compare", nargs="+", metavar="DIR", help="run each version (PYTHONPATH=DIR)")
    ap.add_argument("--pairs", type=int, default=2, help="rounds of --compare (A, B, A, B, ...)")
    args = ap.parse_args()
    if args.compare:
        compare(args)
        return
    torch.set_num_threads(1)
    import inspect

    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure

    import lfd_torch.sim  # noqa: F401  (registers the envs)
    from lfd_torch.sim.tasks import PegInHoleEnv

    # (versions before the envelope have no such argument: their episodes are the unbounded ones)
    has_workspace = "workspace" in inspect.signature(PegInHoleEnv.__init__).parameters
    kw = {"workspace": None} if args.no_workspace and has_workspace else {}
    train_env = TimedEnv(gym.make("lfd_torch/PegInHole-v0", **kw))
    eval_env = gym.make("lfd_torch/PegInHole-v0", **kw)
    model = SAC(
        "MlpPolicy",
        train_env,
        learning_rate=3e-4,
        buffer_size=3000,
        learning_starts=0,
        batch_size=64,
        tau=0.005,
        gamma=0.99,
        train_freq=(1, "episode"),
        gradient_steps=50,
        target_entropy=-7.0,
        policy_kwargs={"net_arch": [32, 32]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    model.set_logger(configure(tempfile.mkdtemp(prefix="sac_bench_"), ["csv", "stdout"]))
    t_train = [0.0]
    c_train = [0.0]
    t_log = [0.0]
    orig_train, orig_dump = model.train, model.logger.dump

    def timed_train(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        orig_train(*a, **k)
        t_train[0] += time.perf_counter() - t
        c_train[0] += time.process_time() - c

    def timed_dump(*a, **k):
        t = time.perf_counter()
        orig_dump(*a, **k)
        t_log[0] += time.perf_counter() - t

    model.train = timed_train
    model.logger.dump = timed_dump
    rows: list[dict[str, float]] = []

    class PerEpisode(BaseCallback):
        """At each episode end: one evaluation episode, a logger record, the time split."""

        def _on_training_start(self) -> None:
            self.t0, self.c0 = time.perf_counter(), time.process_time()
            # (the first reset ran in SB3's set-up, before this: not part of episode 0's row)
            self.marks = (train_env.seconds, t_train[0], t_log[0], train_env.cpu, c_train[0])
            self.n_steps = 0

        def _on_step(self) -> bool:
            self.n_steps += 1
            if not self.locals["dones"][0]:
                return True
            t, c = time.perf_counter(), time.process_time()
            obs, _ = eval_env.reset(seed=10_000 + len(rows))
            done, ev_steps = False, 0
            while not done:
                a, _ = self.model.predict(obs, deterministic=True)
                obs, _, term, trunc, info = eval_env.step(a)
                done, ev_steps = term or trunc, ev_steps + 1
            t_eval, c_eval = time.perf_counter() - t, time.process_time() - c
            self.logger.record("bench/eval_steps", ev_steps)
            self.logger.record("bench/eval_success", float(info["success"]))
            self.logger.dump(self.num_timesteps)
            now, cnow = time.perf_counter(), time.process_time()
            env0, tr0, lg0, cenv0, ctr0 = self.marks
            rows.append(
                {
                    "wall": now - self.t0,
                    "env": train_env.seconds - env0,
                    "train": t_train[0] - tr0,
                    "eval": t_eval,
                    "log": t_log[0] - lg0,
                    "steps": self.n_steps,
                    "eval_steps": ev_steps,
                    "cpu": cnow - self.c0,
                    "cpu_env": train_env.cpu - cenv0,
                    "cpu_train": c_train[0] - ctr0,
                    "cpu_eval": c_eval,
                }
            )
            self.t0, self.c0, self.n_steps = time.perf_counter(), time.process_time(), 0
            self.marks = (train_env.seconds, t_train[0], t_log[0], train_env.cpu, c_train[0])
            return True

    class StopAfter(BaseCallback):
        """Ends ``learn`` at the end of training episode ``n``."""

        def __init__(self, n: int) -> None:
            super().__init__()
            self.n, self.done = n, 0

        def _on_step(self) -> bool:
            self.done += int(self.locals["dones"][0])
            return self.done < self.n

    # SB3 runs the 50 updates between an episode and the next one: a row's "gradient updates" are
    # those after the previous episode (the per-episode mean over rows 1.. is unaffected)
    prof = cProfile.Profile() if args.profile else None
    if prof is not None:
        prof.enable()
    model.learn(total_timesteps=10**9, callback=[PerEpisode(), StopAfter(args.episodes + 1)])
    if prof is not None:
        prof.disable()
    print(
        f"\n# SAC on lfd_torch/PegInHole-v0, {len(rows)} training episodes, lfd_torch at {lfd_torch.__file__}"
    )
    print(
        "| episode | policy steps | wall [s] | env | gradient updates | evaluation (steps) "
        "| logging | other |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for i, r in enumerate(rows):
        other = r["wall"] - r["env"] - r["train"] - r["eval"] - r["log"]
        print(
            f"| {i} | {r['steps']} | {r['wall']:.2f} | {r['env']:.2f} | {r['train']:.2f} | "
            f"{r['eval']:.2f} ({r['eval_steps']}) | {r['log']:.3f} | {other:.2f} |"
        )
    keep = rows[1:] or rows  # the first episode includes one-off costs (kernels, first scene)
    tot = {k: float(np.sum([r[k] for r in keep])) for k in ("wall", "env", "train", "eval", "log")}
    other = tot["wall"] - tot["env"] - tot["train"] - tot["eval"] - tot["log"]
    pct = {k: 100 * v / tot["wall"] for k, v in tot.items()}
    print(
        f"\nshares over episodes 1..{len(rows) - 1}: env {pct['env']:.0f} %, gradient updates "
        f"{pct['train']:.0f} %, evaluation {pct['eval']:.0f} %, logging {pct['log']:.1f} %, "
        f"other {100 * other / tot['wall']:.0f} %; "
        f"wall per episode {tot['wall'] / len(keep):.2f} s, env per policy step "
        f"{1e3 * tot['env'] / sum(r['steps'] for r in keep):.1f} ms"
    )
    cpu = {k: float(np.sum([r[k] for r in keep])) for k in ("cpu", "cpu_env", "cpu_train", "cpu_eval")}
    print(
        f"process CPU time over episodes 1..{len(rows) - 1} (less load-dependent than the wall "
        f"clock): per episode "
        f"{cpu['cpu'] / len(keep):.2f} s; env {100 * cpu['cpu_env'] / cpu['cpu']:.0f} %, gradient "
        f"updates {100 * cpu['cpu_train'] / cpu['cpu']:.0f} %, evaluation "
        f"{100 * cpu['cpu_eval'] / cpu['cpu']:.0f} %; env per policy step "
        f"{1e3 * cpu['cpu_env'] / sum(r['steps'] for r in keep):.1f} ms, gradient updates "
        f"{cpu['cpu_train']:.2f} s; load average {os.getloadavg()[0]:.1f}"
    )
    if args.json:
        summary = {
            "wall_per_episode": tot["wall"] / len(keep),
            "env_ms_per_policy_step": 1e3 * tot["env"] / sum(r["steps"] for r in keep),
            "cpu_env_ms_per_policy_step": 1e3 * cpu["cpu_env"] / sum(r["steps"] for r in keep),
            "cpu_per_episode": cpu["cpu"] / len(keep),
            "cpu_train_s": cpu["cpu_train"],
            "train_s": tot["train"],
            "shares": {k: pct[k] for k in ("env", "train", "eval", "log")},
            "policy_steps": [r["steps"] for r in rows],
            "eval_steps": [r["eval_steps"] for r in rows],
            "load": os.getloadavg()[0],
        }
        print("JSON " + json.dumps(summary))
    if prof is not None:
        out = io.StringIO()
        st = pstats.Stats(prof, stream=out)
        total = st.total_tt
        print(f"\ncProfile of the whole run (episodes 0..{len(rows) - 1}), top {args.profile} by own time:\n")
        print("| function | calls | own time [s] | share |")
        print("|---|---:|---:|---:|")
        rows_p = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[: args.profile]
        for (file, line, fn), (_cc, nc, tt, _ct, _callers) in rows_p:
            where = f"{os.path.basename(file)}:{line}({fn})" if line else fn
            print(f"| `{where}` | {nc} | {tt:.3f} | {100 * tt / total:.0f} % |")


def compare(args: argparse.Namespace) -> None:
    """``--compare``: this script per version, alternating, one row per run (see the docstring)."""
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--episodes",
        str(args.episodes),
        "--seed",
        str(args.seed),
    ]
    cmd += ["--json"] + (["--no-workspace"] if args.no_workspace else [])
    print(
        "| run | version | load avg | wall per episode [s] | env per policy step [ms] | env CPU per "
        "policy step [ms] | gradient updates CPU [s] | env / updates / evaluation / logging [%] "
        "| policy steps (eval) |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---|---|")
    k = 0
    for _ in range(args.pairs):
        for d in args.compare:
            env = dict(os.environ, PYTHONPATH=os.path.abspath(d), OMP_NUM_THREADS="1")
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
            r = json.loads(next(ln for ln in out.splitlines() if ln.startswith("JSON "))[5:])
            sh = r["shares"]
            k += 1
            print(
                f"| {k} | `{d}` | {r['load']:.1f} | {r['wall_per_episode']:.2f} | "
                f"{r['env_ms_per_policy_step']:.1f} | {r['cpu_env_ms_per_policy_step']:.1f} | "
                f"{r['cpu_train_s']:.2f} | {sh['env']:.0f} / {sh['train']:.0f} / {sh['eval']:.0f} / "
                f"{sh['log']:.1f} | {r['policy_steps']} ({r['eval_steps']}) |",
                flush=True,
            )


if __name__ == "__main__":
    main()
