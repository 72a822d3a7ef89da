"""Mixture benchmarks: lfd_torch vs scikit-learn / gmr / a per-step numpy loop, in one process.

Data: 7 demonstrations x 1000 steps of [t, x, y, z] (time + 3-D position). Every figure is the
median of repeats; ratios are peer time / our time (> 1 means we are faster). ``--threads 1``
(default) runs both sides on one thread (OMP / MKL / OpenBLAS / torch), so the comparison is not about
core counts; ``--threads 2`` lets both use the machine's two cores (numpy's BLAS and torch alike).

Run:  .venv/bin/python benchmarks/bench_mixtures.py [--repeats 5] [--threads 1] [--json out.json]
"""

from __future__ import annotations

import os
import sys

_threads = "1"
if "--threads" in sys.argv:
    _threads = sys.argv[sys.argv.index("--threads") + 1]
os.environ.setdefault("OMP_NUM_THREADS", _threads)
os.environ.setdefault("MKL_NUM_THREADS", _threads)
os.environ.setdefault("OPENBLAS_NUM_THREADS", _threads)

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from gmr import GMM as PeerGMM  # noqa: E402
from sklearn.mixture import GaussianMixture  # noqa: E402

from lfd_torch import GMM, TPGMM  # noqa: E402
from lfd_torch.mixtures import select_gmm  # noqa: E402

torch.set_num_threads(int(_threads))
warnings.filterwarnings("ignore")


def demos(n_demos: int = 7, n_steps: int = 1000, seed: int = 0) -> np.ndarray:
    """(n_demos, n_steps, 4) time + position curves with per-demo variation."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n_steps)
    out = []
    for i in range(n_demos):
        amp = 1 + 0.1 * rng.standard_normal()
        pos = np.stack([0.3 * np.sin(3 * t) * amp, 0.2 * np.cos(2 * t) + 0.01 * i, 0.1 * t**2], -1)
        out.append(np.concatenate([t[:, None], pos + 0.002 * rng.standard_normal((n_steps, 3))], -1))
    return np.stack(out)


def median_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def numpy_tpgmr_loop(w, mu, sig, a, b, t) -> np.ndarray:
    """Per step: product of the J transformed Gaussians per component, then gmr's conditioning."""
    j_frames, k_comp = mu.shape[:2]
    out = []
    for tn in t:
        fm, fc = [], []
        for k in range(k_comp):
            lam = np.zeros((4, 4))
            info = np.zeros(4)
            for j in range(j_frames):
                prec = np.linalg.inv(a[j] @ sig[j, k] @ a[j].T)
                lam += prec
                info += prec @ (a[j] @ mu[j, k] + b[j])
            c = np.linalg.inv(lam)
            fm.append(c @ info)
            fc.append(c)
        peer = PeerGMM(k_comp, priors=w, means=np.array(fm), covariances=np.array(fc))
        out.append(peer.predict(np.array([0]), np.array([[tn]]))[0])
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    r = args.repeats
    d = demos()
    x_np = d.reshape(-1, 4)
    x_t = torch.from_numpy(x_np)
    rows = []

    # 1. single GMM fit, K = 8 (defaults on both sides: tol 1e-3, max_iter 100, one init)
    ours = median_time(lambda: GMM(8, seed=0).fit(x_t), r)
    peer = median_time(lambda: GaussianMixture(8, random_state=0).fit(x_np), r)
    q_ours = float(GMM(8, seed=0).fit(x_t).score(x_t))
    q_peer = GaussianMixture(8, random_state=0).fit(x_np).score(x_np)
    rows.append(
        (
            "GMM fit K=8, N=7000, D=4 vs sklearn",
            ours,
            peer,
            ">= 1x",
            f"score ours {q_ours:.3f} / sklearn {q_peer:.3f}",
        )
    )

    # 2. BIC sweep K = 1..15 x 3 inits
    ours = median_time(lambda: select_gmm(x_t, ks=range(1, 16), n_init=3), max(1, r // 2))

    def sk_sweep() -> int:
        bics = [GaussianMixture(k, n_init=3, random_state=0).fit(x_np).bic(x_np) for k in range(1, 16)]
        return int(np.argmin(bics)) + 1

    peer = median_time(sk_sweep, max(1, r // 2))
    k_ours = select_gmm(x_t, ks=range(1, 16), n_init=3).best_k
    rows.append(
        (
            "BIC sweep K=1..15 x 3 inits vs sklearn loop",
            ours,
            peer,
            ">= 5x",
            f"best K ours {k_ours} / sklearn {sk_sweep()}",
        )
    )

    # 3. GMR, 1000 queries (ours: means + covariances; gmr: means only)
    gmm = GMM(8, seed=0).fit(x_t)
    peer_gmm = PeerGMM(
        8, priors=gmm.weights.numpy(), means=gmm.means.numpy(), covariances=gmm.covariances.numpy()
    )
    q = torch.linspace(0, 1, 1000, dtype=torch.float64).unsqueeze(-1)
    q_np = q.numpy()
    ours = median_time(lambda: gmm.predict(q, [0], [1, 2, 3]), r)
    peer = median_time(lambda: peer_gmm.predict(np.array([0]), q_np), r)
    err = float(
        np.abs(gmm.predict(q, [0], [1, 2, 3])[0].numpy() - peer_gmm.predict(np.array([0]), q_np)).max()
    )
    rows.append(("GMR 1000 queries vs gmr.GMM.predict", ours, peer, ">= 10x", f"max |diff| {err:.1e}"))

    # 4. TP-GMR trajectory, J = 2, K = 8, 200 steps vs a per-step numpy loop
    ang = 0.4
    rot = np.array([[math.cos(ang), -math.sin(ang), 0], [math.sin(ang), math.cos(ang), 0], [0, 0, 1]])
    a = np.stack([np.eye(4), np.block([[np.eye(1), np.zeros((1, 3))], [np.zeros((3, 1)), rot]])])
    b = np.array([[0, 0, 0, 0], [0, 0.3, 0.1, 0.05]], dtype=float)
    local = np.stack([np.linalg.solve(a[j], (x_np - b[j]).T).T for j in range(2)])
    tp = TPGMM(8, seed=0).fit(torch.from_numpy(local))
    t200 = torch.linspace(0, 1, 200, dtype=torch.float64)
    a_t, b_t = torch.from_numpy(a), torch.from_numpy(b)
    w, mu, sig = tp.weights.numpy(), tp.means.numpy(), tp.covariances.numpy()
    ours = median_time(lambda: tp.predict(t200, a_t, b_t, [0], [1, 2, 3]), r)
    peer = median_time(lambda: numpy_tpgmr_loop(w, mu, sig, a, b, t200.numpy()), max(1, r // 2))
    err = float(
        np.abs(
            tp.predict(t200, a_t, b_t, [0], [1, 2, 3])[0].numpy()
            - numpy_tpgmr_loop(w, mu, sig, a, b, t200.numpy())
        ).max()
    )
    rows.append(
        ("TP-GMR J=2 K=8 200 steps vs numpy per-step loop", ours, peer, ">= 20x", f"max |diff| {err:.1e}")
    )

    # 5. one controller-sized query (M = 1)
    q1 = torch.tensor([[0.5]], dtype=torch.float64)
    one_gmr = median_time(lambda: gmm.predict(q1, [0], [1, 2, 3]), 200)
    one_peer = median_time(lambda: peer_gmm.predict(np.array([0]), q1.numpy()), 200)
    rows.append(
        ("one GMR query (M=1, K=8) vs gmr", one_gmr, one_peer, "info", f"{1e6 * one_gmr:.0f} us per query")
    )
    t1 = torch.tensor([0.5], dtype=torch.float64)
    one_tp = median_time(lambda: tp.predict(t1, a_t, b_t, [0], [1, 2, 3]), 200)
    rows.append(
        ("one TP-GMR step (J=2, K=8)", one_tp, float("nan"), "info", f"{1e6 * one_tp:.0f} us per step")
    )

    print(
        f"# lfd_torch mixture benchmarks — {time.strftime('%Y-%m-%d')} — "
        f"{platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__}, {args.threads} thread(s) each side\n"
    )
    print("| case | ours (ms) | peer (ms) | ratio peer/ours | target | note |")
    print("|---|---:|---:|---:|---|---|")
    for name, o, p, target, note in rows:
        ratio = p / o if p == p else float("nan")
        print(f"| {name} | {1e3 * o:.2f} | {1e3 * p:.2f} | {ratio:.1f}x | {target} | {note} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                [dict(case=n, ours_s=o, peer_s=p, target=t, note=note) for n, o, p, t, note in rows],
                fh,
                indent=1,
            )


if __name__ == "__main__":
    main()
