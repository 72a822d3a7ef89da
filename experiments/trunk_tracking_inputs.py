"""How the tracking task's input rows of A, b decide whether the cup position informs the model
(README: Continuum trunk robot, experiment 2). On a recorded tracking dataset, leave-one-out: fit the
time-invariant TP-GMM on all demonstrations but one, regress the attractor pose from the held-out
demonstration's cup poses and compare with its own encoded attractors.

    python experiments/trunk_tracking_inputs.py DATASET_DIR [--out results/.../inputs.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lfd_torch.data import DemonstrationSet
from lfd_torch.geometry import quat_angle
from lfd_torch.policies.attractor import TrackModel, align_to, encode_attractors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--k", type=int, default=5)
    a = ap.parse_args()
    torch.set_num_threads(1)
    ds = list(DemonstrationSet.from_lerobot(a.dataset))

    def cols(d):
        return (
            d.timestamps.double(),
            d.ee_position.double(),
            d.ee_quaternion.double(),
            d.extras["cup_position"].double(),
            d.extras["cup_quaternion"].double(),
        )

    out: dict[str, dict[str, float]] = {}
    for orientation in ("quaternion", "tangent"):
        for form in ("world", "object"):
            pe, oe, var = [], [], []
            for i in range(len(ds)):
                train = [cols(d) for j, d in enumerate(ds) if j != i]
                m = TrackModel(n_components=a.k, orientation=orientation, input_frame=form).fit(
                    *zip(*train, strict=True)
                )
                var.append(float(m.X_frames[0, 0, :, :3].var(0).sum()))
                t, p, q, cp, cq = cols(ds[i])
                ph, qh = encode_attractors(t, p, q)
                pp, qp = m.predict(cp, cq)
                pe.append(float((pp - ph).norm(dim=-1).mean()))
                oe.append(float(np.degrees(quat_angle(qp, align_to(qh, qp), validate=False).mean())))
            out[f"{orientation}/{form}"] = {
                "cup_frame_input_variance_m2": float(np.mean(var)),
                "loo_attractor_position_error_m": float(np.mean(pe)),
                "loo_attractor_orientation_error_deg": float(np.mean(oe)),
            }
    text = json.dumps(out, indent=2)
    print(text)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
