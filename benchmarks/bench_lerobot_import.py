"""Benchmark: import a LeRobot v3.0 dataset (100 episodes x 1000 frames) into episode tensors.

Compares, on the same dataset written by our exporter:

- ``lfd_torch.data.import_lerobot`` — bulk pyarrow reads, one split per episode (target < 1 s);
- lerobot's own frame-by-frame path — ``LeRobotDataset(repo_id, root)`` then ``ds[i]`` for every frame,
  stacking the frames of each episode into tensors (the same result as ours).

Times are medians over repeats of the warm call (modules imported, dataset files in the page cache);
lerobot's constructor time is reported separately from its iteration. Run::

    .venv/bin/python benchmarks/bench_lerobot_import.py [--episodes 100] [--frames 1000] [--root DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="bench_hf_home_"))

import torch  # noqa: E402

from lfd_torch.data import import_lerobot, synthetic_set  # noqa: E402


def _median_time(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def lerobot_frame_by_frame(root: Path, repo_id: str) -> tuple[float, float, int]:
    """Load with LeRobotDataset and iterate every frame; returns (init s, iterate s, episodes)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t0 = time.perf_counter()
    ds = LeRobotDataset(repo_id, root=root)
    t1 = time.perf_counter()
    episodes: dict[int, dict[str, list[torch.Tensor]]] = {}
    for i in range(len(ds)):
        item = ds[i]
        ep = episodes.setdefault(int(item["episode_index"]), {})
        for k, v in item.items():
            if isinstance(v, torch.Tensor):
                ep.setdefault(k, []).append(v)
    tensors = {e: {k: torch.stack(v) for k, v in ep.items()} for e, ep in episodes.items()}
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, len(tensors)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=7, help="repeats of our import")
    p.add_argument("--lerobot-repeats", type=int, default=3, help="repeats of lerobot's iteration")
    p.add_argument(
        "--root", type=Path, default=None, help="dataset dir (written if absent, reused if present)"
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    root = (
        args.root
        or Path(tempfile.mkdtemp(prefix="bench_lerobot_")) / f"synthetic_{args.episodes}x{args.frames}"
    )
    repo_id = "local/bench"
    if not (root / "meta/info.json").is_file():
        ds = synthetic_set(args.episodes, args.frames, fps=100, seed=0)
        t0 = time.perf_counter()
        ds.to_lerobot(root, repo_id=repo_id)
        print(f"export (our exporter via lerobot add_frame/save_episode): {time.perf_counter() - t0:.1f} s")

    import_lerobot(root)  # warm-up: imports, page cache
    ours, ours_all = _median_time(lambda: import_lerobot(root), args.repeats)
    back = import_lerobot(root)
    assert len(back) == args.episodes and back.num_frames == args.episodes * args.frames

    inits, iters = [], []
    for _ in range(args.lerobot_repeats):
        init_s, iter_s, n = lerobot_frame_by_frame(root, repo_id)
        assert n == args.episodes
        inits.append(init_s)
        iters.append(iter_s)
    lr_iter, lr_init = statistics.median(iters), statistics.median(inits)

    print(
        f"machine: {platform.machine()} {platform.processor() or ''}, {os.cpu_count()} cores, "
        f"torch threads {args.threads}, python {platform.python_version()}, torch {torch.__version__}"
    )
    print(f"dataset: {args.episodes} episodes x {args.frames} frames, {len(back[0].present_fields())} fields")
    ours_runs = [round(t * 1e3) for t in ours_all]
    lr_runs = [round(t * 1e3) for t in iters]
    print(f"lfd_torch import_lerobot      median {ours * 1e3:8.1f} ms  (runs {ours_runs})")
    print(f"lerobot LeRobotDataset(...)   median {lr_init * 1e3:8.1f} ms")
    print(f"lerobot ds[i] for every frame median {lr_iter * 1e3:8.1f} ms  (runs {lr_runs})")
    ratio, ratio_init = lr_iter / ours, (lr_iter + lr_init) / ours
    print(f"ratio lerobot iteration / ours: {ratio:.0f}x; incl. lerobot init: {ratio_init:.0f}x")
    print(f"target < 1 s: {'met' if ours < 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
