"""DTW benchmark: lfd_torch.align.dtw (both back ends) vs tslearn.metrics.dtw_path, in one process.

Data: 10 demonstrations x 1000 steps x 7 dims (a smooth 7-D base trajectory, time-warped differently per
demo, plus noise), aligned to the first one; cost *and* path, as a user needs them for alignment.
Reports the median of repeats and the ratio tslearn time / ours (> 1 means ours is faster).

    python benchmarks/bench_dtw.py [--repeats 7] [--write]   # --write appends a section to RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import textwrap
import time
from pathlib import Path

import numpy as np
import torch
import tslearn
from tslearn.metrics import dtw_path

from lfd_torch.align import dtw

torch.set_num_threads(1)  # small per-row ops; 2 threads on 2 shared cores stall (see DESIGN.md)


def make_demos(m: int = 10, n: int = 1000, d: int = 7, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    freqs = rng.uniform(0.5, 2.0, d)
    phases = rng.uniform(0, np.pi, d)
    out = []
    for _ in range(m):
        a = rng.uniform(-0.4, 0.4)
        warp = s + a * s * (1 - s)  # monotone time warp
        x = np.sin(2 * np.pi * freqs * warp[:, None] + phases) + 0.01 * rng.standard_normal((n, d))
        out.append(x)
    return np.stack(out)


def timeit_interleaved(fns: dict, repeats: int) -> dict:
    """Median time of each function; one call of each per round, so load changes hit all alike."""
    for fn in fns.values():
        fn()  # warm-up (numba compilation, allocator)
    times: dict = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()

    X = make_demos()
    ref = X[0]
    Xt = torch.from_numpy(X)
    reft = torch.from_numpy(ref)

    # first calls in this process: tslearn pays its one-off numba compilation here
    t0 = time.perf_counter()
    dtw_path(X[0], ref)
    t_first_ts = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = dtw(Xt, reft, backend="torch")
    t_first_torch = time.perf_counter() - t0
    # parity: same cost and path as tslearn
    for m in range(X.shape[0]):
        p, c = dtw_path(X[m], ref)
        assert np.array_equal(np.asarray(p), r.paths[m].numpy()), f"path mismatch for demo {m}"
        assert abs(c - float(r.cost[m])) <= 1e-9 * max(1.0, c), f"cost mismatch for demo {m}"

    rows = []
    for band in (None, 100):
        kw = {} if band is None else {"global_constraint": "sakoe_chiba", "sakoe_chiba_radius": band}
        t = timeit_interleaved(
            {
                "tslearn": lambda kw=kw: [dtw_path(x, ref, **kw) for x in X],
                "torch": lambda band=band: dtw(Xt, reft, band=band, backend="torch"),
                "auto": lambda band=band: dtw(Xt, reft, band=band, backend="auto"),
            },
            args.repeats,
        )
        rows.append((band, t["tslearn"], t["torch"], t["auto"]))

    cpu = platform.processor() or platform.machine()
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())

    def para(txt: str) -> list[str]:
        return textwrap.wrap(" ".join(txt.split()), width=104)

    lines = ["## DTW (`benchmarks/bench_dtw.py`)", ""]
    lines += para(
        f"""{dt.date.today().isoformat()}, {cpu}, {os.cpu_count()} cores shared with other jobs (load
        average {load}), torch {torch.__version__} CPU with {torch.get_num_threads()} thread, tslearn
        {tslearn.__version__}. 10 demos x 1000 steps x 7 dims (time-warped smooth curves + noise),
        float64, aligned to demo 0, cost + path. Median of {args.repeats} warm rounds (the three variants
        interleaved in each round); ratio = tslearn time / ours (> 1: ours faster). `auto` is what
        `lfd_torch.align.dtw` uses by default on CPU: tslearn's numba kernel with the demos in parallel
        threads (its kernels release the GIL), plus our input checks and the differentiable path cost.
        Parity checked in the same run: identical paths, costs within 1e-9."""
    )
    lines += [
        "",
        "| band | tslearn loop | ours, `torch` back end | ratio | ours, `auto` (default) | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for band, t_ts, t_torch, t_auto in rows:
        lines.append(
            f"| {band if band is not None else 'none'} | {1e3 * t_ts:.1f} ms | {1e3 * t_torch:.1f} ms | "
            f"{t_ts / t_torch:.2f}x | {1e3 * t_auto:.1f} ms | **{t_ts / t_auto:.2f}x** |"
        )
    lines.append("")
    lines += para(
        f"""First call in a fresh process: tslearn {t_first_ts:.1f} s (numba compilation, paid once per
        process by the `tslearn` / `auto` back ends); `torch` back end {t_first_torch:.2f} s (nothing to
        compile). The torch back end (batched row-wise DP solved with cumsum + cummin, ~10 small tensor
        ops per row of the cost matrix; an anti-diagonal wavefront version was 3x slower still) is bound
        by per-op overhead on CPU, which is why `auto` ships tslearn there; it is the back end for GPU
        tensors and for installs without tslearn."""
    )
    lines += ["", "Reproduce: `.venv/bin/python benchmarks/bench_dtw.py [--write]`."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        path = Path(__file__).with_name("RESULTS.md")
        if not path.exists():
            path.write_text("# Benchmark results\n")
        with path.open("a") as f:
            f.write("\n" + text)


if __name__ == "__main__":
    main()
