"""A small end-to-end TP-GMM run on generated demonstrations that ends in a results table and plots.

Pipeline: generated two-phase demonstrations -> LeRobot v3.0 dataset on disk (written by ``lerobot``)
-> read back -> resampled, projected into the initial and goal frames -> TP-GMM with K by BIC ->
alpha-TP-GMR (seed 000 eq. 3-4) for the demonstrations' own frames (retrieval, leave-one-out) and
for novel start poses -> metrics table (markdown + CSV) and plots.

The demonstrations come from ``lfd_torch.data.synthetic`` (smooth, not physical): this job checks the
data and model path end to end; the simulated assembly experiments replace it.

Run:  .venv/bin/python experiments/demo_tpgmm.py [--out outputs/demo] [--demos 9] [--seed 0]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="lfd_torch_hf_"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from lfd_torch import TPGMM  # noqa: E402
from lfd_torch.data import DemonstrationSet, aligned_batch, task_frame_params  # noqa: E402
from lfd_torch.data.synthetic import synthetic_set  # noqa: E402
from lfd_torch.geometry import project_demos_to_frames  # noqa: E402
from lfd_torch.mixtures import frame_weights_from_demos, select_tpgmm  # noqa: E402


def fit_policy(xf: torch.Tensor, seed: int) -> tuple[TPGMM, dict]:
    """TP-GMM with K chosen by BIC over 2..10 (3 restarts each), in one batched sweep."""
    res = select_tpgmm(xf, ks=range(2, 11), n_init=3, seed=seed)
    return res.model, {"best_k": res.best_k, "bic": [round(float(v), 1) for v in res.bic]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="outputs/demo")
    ap.add_argument("--demos", type=int, default=9)
    ap.add_argument("--steps", type=int, default=100, help="resampled length per demonstration")
    ap.add_argument("--novel", type=int, default=50, help="novel start poses for generalisation")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    # 1. demonstrations -> LeRobot dataset -> back
    demos = synthetic_set(args.demos, num_steps=(180, 260), seed=args.seed, dtype=torch.float32)
    root = out / "dataset"
    demos.to_lerobot(root, repo_id="local/lfd_torch_demo", overwrite=True)
    ds = DemonstrationSet.from_lerobot(root)
    print(f"dataset: {len(ds)} episodes written and read back from {root}")

    # 2. model inputs: [t, x, y, z] aligned to a common length, seen from the initial and goal frames
    batch = aligned_batch(ds, ("ee_position",), length=args.steps, dtype=torch.float64)
    x = batch.values  # (B, T, 4)
    a, b = task_frame_params(
        ds, ("initial_pose", "goal_pose"), dtype=torch.float64
    )  # (B, 2, 4, 4), (B, 2, 4)
    xf = project_demos_to_frames(x, a, b)  # (J, B T, 4)
    per_demo = xf.view(2, len(ds), args.steps, 4)
    t = batch.time.to(torch.float64)

    # 3. model selection + frame weights from all demos (for the plots)
    tp, sel = fit_policy(xf, args.seed)
    alpha = frame_weights_from_demos(per_demo, dims=[1, 2, 3]).at(t)
    print(f"TP-GMM: K = {sel['best_k']} by BIC")

    # 4. retrieval, leave-one-out: fit on B - 1 demos, reproduce the held-out demo from its own frames
    rows = []
    for method, use_alpha in (("tp-gmr", False), ("alpha-tp-gmr", True)):
        errs, end_errs = [], []
        for i in tqdm(range(len(ds)), desc=f"leave-one-out {method}", leave=False):
            keep = [j for j in range(len(ds)) if j != i]
            sub = per_demo[:, keep].reshape(2, -1, 4)
            model = TPGMM(sel["best_k"], seed=args.seed, n_init=3).fit(sub)
            fw = frame_weights_from_demos(per_demo[:, keep], dims=[1, 2, 3]).at(t) if use_alpha else None
            mean, _ = model.predict(t, a[i], b[i], [0], [1, 2, 3], frame_weights=fw, fusion="outputs")
            err = (mean - x[i, :, 1:]).norm(dim=-1)
            errs.append(float(err.mean()))
            end_errs.append(float(err[-1]))
        rows.append(
            {
                "method": method,
                "condition": "retrieval (leave-one-out)",
                "n": len(ds),
                "mean_position_error_mm": 1e3 * sum(errs) / len(errs),
                "final_position_error_mm": 1e3 * sum(end_errs) / len(end_errs),
            }
        )

    # 5. novel start poses: the generated trajectory must end at the goal
    g = torch.Generator().manual_seed(args.seed + 1)
    novel = []
    for method, use_alpha in (("tp-gmr", False), ("alpha-tp-gmr", True)):
        end_errs, start_errs = [], []
        for _ in range(args.novel):
            i = int(torch.randint(len(ds), (), generator=g))
            a_new, b_new = a[i].clone(), b[i].clone()
            b_new[0, 1:] = b[i, 0, 1:] + 0.05 * torch.randn(3, generator=g, dtype=torch.float64)
            mean, _ = tp.predict(
                t, a_new, b_new, [0], [1, 2, 3], frame_weights=alpha if use_alpha else None, fusion="outputs"
            )
            end_errs.append(float((mean[-1] - b_new[1, 1:]).norm()))
            start_errs.append(float((mean[0] - b_new[0, 1:]).norm()))
            if method == "alpha-tp-gmr" and len(novel) < 8:
                novel.append(mean)
        rows.append(
            {
                "method": method,
                "condition": "novel start poses (+-5 cm)",
                "n": args.novel,
                "mean_position_error_mm": float("nan"),
                "final_position_error_mm": 1e3 * sum(end_errs) / len(end_errs),
                "start_position_error_mm": 1e3 * sum(start_errs) / len(start_errs),
            }
        )

    # 6. table, CSV, JSON
    header = (
        "| method | condition | n | mean pos. error (mm) | final pos. error (mm) | start pos. error (mm) |"
    )
    lines = [header, "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['condition']} | {r['n']} | {r['mean_position_error_mm']:.2f} | "
            f"{r['final_position_error_mm']:.2f} | {r.get('start_position_error_mm', float('nan')):.2f} |"
        )
    table = "\n".join(lines)
    (out / "results.md").write_text(table + "\n")
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    (out / "results.json").write_text(json.dumps({"selection": sel, "rows": rows}, indent=1))

    # 7. plots: demos + Gaussians in both frames; generated trajectories for novel starts
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for j, name in enumerate(("initial frame", "goal frame")):
        ax = axes[j]
        for d in range(len(ds)):
            ax.plot(per_demo[j, d, :, 1], per_demo[j, d, :, 3], color="0.6", lw=0.8)
        for k in range(tp.n_components):
            mu = tp.means[j, k, [1, 3]]
            cov = tp.covariances[j, k][[1, 3]][:, [1, 3]]
            vals, vecs = torch.linalg.eigh(cov)
            ang = torch.linspace(0, 2 * torch.pi, 60, dtype=torch.float64)
            circle = torch.stack([ang.cos(), ang.sin()], -1) * (2 * vals.clamp_min(0).sqrt())
            ell = circle @ vecs.T + mu
            ax.fill(ell[:, 0], ell[:, 1], alpha=0.3)
        ax.set_title(f"demos + Gaussians (2 sigma), {name}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.axis("equal")
    ax = axes[2]
    for d in range(len(ds)):
        ax.plot(x[d, :, 1], x[d, :, 3], color="0.7", lw=0.8, label="demos" if d == 0 else None)
    for m_i, mean in enumerate(novel):
        ax.plot(
            mean[:, 0],
            mean[:, 2],
            color="C3",
            lw=1.2,
            label="alpha-TP-GMR, novel start" if m_i == 0 else None,
        )
    ax.set_title("world frame: demos and generated trajectories")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tpgmm_demo.png", dpi=110)
    fig2, ax2 = plt.subplots(figsize=(6, 3))
    ax2.plot(t, alpha[0], label="initial frame")
    ax2.plot(t, alpha[1], label="goal frame")
    ax2.set_xlabel("phase t")
    ax2.set_ylabel("alpha (seed 000 eq. 4)")
    ax2.legend()
    fig2.tight_layout()
    fig2.savefig(out / "frame_weights.png", dpi=110)

    print()
    print(table)
    print(
        f"\nwrote {out}/results.md, results.csv, results.json, tpgmm_demo.png, frame_weights.png "
        f"in {time.perf_counter() - t_start:.1f} s"
    )


if __name__ == "__main__":
    main()
