"""cProfile of one episode of every registered env in its default action mode (holding action).

Prints, per env, the top entries by own time (``tottime``) as a markdown table, for
``benchmarks/RESULTS.md``. The holding action is the env's own action that keeps the current pose
(PCB ``pose``), the 25 N fixed force (peg ``force``) or the joint target (snap-fit ``joint_delta``).

Run: ``python benchmarks/profile_envs.py [--top 12] [--time 4.0]``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats

os.environ.setdefault("OMP_NUM_THREADS", "1")

ENV_IDS = ("lfd_torch/PCBInsertion-v0", "lfd_torch/PegInHole-v0", "lfd_torch/SnapFit-v0")


def make(env_id: str, seconds: float):
    """The registered env with an episode limit of ``seconds``."""
    import gymnasium as gym

    import lfd_torch.sim  # noqa: F401  (registers the envs)

    return gym.make(env_id, max_episode_time=seconds)


def episode(env) -> int:
    """One episode (to its end) with the holding action; returns the physics steps."""
    env.reset(seed=0)
    a = env.unwrapped.holding_action()
    while True:
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    return int(round(env.unwrapped.data.time * 1000))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--time", type=float, default=4.0, help="simulated seconds per episode")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    for env_id in ENV_IDS:
        episode(make(env_id, 1.0))  # warm-up: imports, kernels
        env = make(env_id, args.time)  # construction is not profiled
        prof = cProfile.Profile()
        prof.enable()
        steps = episode(env)
        prof.disable()
        s = io.StringIO()
        st = pstats.Stats(prof, stream=s)
        total = st.total_tt
        print(
            f"\n### {env_id} ({steps} physics steps, {total:.2f} s profiled, "
            f"{1e6 * total / steps:.1f} us/step)\n"
        )
        print("| function | calls | own time [s] | share | per physics step [us] |")
        print("|---|---:|---:|---:|---:|")
        rows = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[: args.top]
        for (file, line, fn), (_cc, nc, tt, _ct, _callers) in rows:
            where = f"{os.path.basename(file)}:{line}({fn})" if line else fn
            print(f"| `{where}` | {nc} | {tt:.3f} | {100 * tt / total:.0f} % | {1e6 * tt / steps:.2f} |")


if __name__ == "__main__":
    main()
