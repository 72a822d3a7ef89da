"""Demonstrations -> per-phase aligned tensors (seed 000 sec. 3.1: separation, DTW, resampling).

:func:`phase_segments` cuts every demonstration at its switch (labels or automatic segmentation) into
an approaching part ``[0, s]`` and an assembling part ``[s, T)`` (the switch sample belongs to both,
so the approach ends where the assembly starts). :func:`align_segments` aligns the segments of one
phase by DTW to their medoid (compared in a chosen frame of each demo, e.g. the pre-assembly frame for
the approach: where the demos agree), warps position, orientation and wrench along the DTW paths and
resamples them to ``N`` points on the phase grid ``t_n = n / (N - 1)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from lfd_torch.align import dtw_align, dtw_medoid, resample
from lfd_torch.align.segmentation import label_switch_indices, relabel_phases, segment_demonstrations
from lfd_torch.data import Demonstration, DemonstrationSet, Pose
from lfd_torch.geometry import quat_align, quat_make_continuous
from lfd_torch.policies.config import AlignmentConfig, SegmentationConfig
from lfd_torch.policies.frames import to_f64_pose

__all__ = ["Segment", "AlignedPhase", "phase_segments", "align_segments", "whole_segments", "prepare_set"]


@dataclass
class Segment:
    """One demonstration's part: ``positions (T, 3)``, ``quaternions (T, 4)``, ``wrench (T, 6)``."""

    positions: Tensor
    quaternions: Tensor
    wrench: Tensor


@dataclass
class AlignedPhase:
    """``M`` aligned segments of one phase on ``N`` phase steps.

    :ivar t: ``(N,)`` phase grid in ``[0, 1]``.
    :ivar positions: ``(M, N, 3)`` world positions.  :ivar quaternions: ``(M, N, 4)`` (sign-continuous).
    :ivar wrench: ``(M, N, 6)`` (module convention).
    """

    t: Tensor
    positions: Tensor
    quaternions: Tensor
    wrench: Tensor

    @property
    def n_demos(self) -> int:
        return self.positions.shape[0]


def _f64(x: Tensor | None, name: str, i: int) -> Tensor:
    if x is None:
        raise ValueError(f"demonstration {i} has no {name}; the LfD policies need it")
    return x.to(torch.float64)


def _segment(d: Demonstration, i: int, lo: int, hi: int) -> Segment:
    w = d.wrench
    pos = _f64(d.ee_position, "ee_position", i)
    wr = torch.zeros(len(d), 6, dtype=torch.float64) if w is None else w.to(torch.float64)
    return Segment(pos[lo:hi], _f64(d.ee_quaternion, "ee_quaternion", i)[lo:hi], wr[lo:hi])


def prepare_set(demos: DemonstrationSet, seg: SegmentationConfig) -> DemonstrationSet:
    """The set with the phase labels the config asks for (``"labels"``: unchanged; ``"auto"``: relabelled
    by :func:`~lfd_torch.align.segmentation.segment_demonstrations`, switch poses re-measured)."""
    if len(demos) == 0:
        raise ValueError("no demonstrations to fit on")
    if seg.source == "labels":
        for i, d in enumerate(demos):
            if d.phase is None:
                raise ValueError(
                    f"demonstration {i} has no phase labels; use segmentation.source='auto' to separate "
                    "the phases from velocity / acceleration"
                )
        return demos
    if seg.source == "auto":
        idx = segment_demonstrations(
            demos,
            smooth_s=seg.smooth_s,
            min_fraction=seg.min_fraction,
            features=list(seg.features),
            still_speed=seg.still_speed,
        )
        return relabel_phases(demos, idx)
    raise ValueError(f"segmentation.source must be 'labels' or 'auto', got {seg.source!r}")


def phase_segments(demos: DemonstrationSet) -> tuple[list[Segment], list[Segment], list[Pose]]:
    """Approaching and assembling segments of every demo and its switch pose (measured at the switch).

    :return: ``(approach, assembly, switch_poses)``, one entry per demonstration.
    """
    switch = label_switch_indices(demos)
    app, ass, poses = [], [], []
    for i, (d, s) in enumerate(zip(demos, switch, strict=True)):
        n = len(d)
        if not 1 <= s <= n - 2:
            raise ValueError(
                f"demonstration {i} has its switch at step {s} of {n}: both phases need >= 2 steps"
            )
        app.append(_segment(d, i, 0, s + 1))
        ass.append(_segment(d, i, s, n))
        pose = d.switch_pose
        if pose is None:
            assert d.ee_position is not None and d.ee_quaternion is not None
            pose = Pose(d.ee_position[s], d.ee_quaternion[s])
        poses.append(to_f64_pose(pose))
    return app, ass, poses


def whole_segments(demos: DemonstrationSet) -> list[Segment]:
    """Every demonstration as one segment (the single-policy baselines)."""
    return [_segment(d, i, 0, len(d)) for i, d in enumerate(demos)]


def align_segments(
    segments: Sequence[Segment], frames: Sequence[Pose], n: int, cfg: AlignmentConfig
) -> AlignedPhase:
    """DTW-align segments (compared as positions in ``frames[m]``) and resample to ``n`` points.

    :param segments: ``M`` segments of one phase.
    :param frames: ``M`` poses in which the positions are compared (e.g. each demo's goal).
    :param n: number of points of the phase grid.
    """
    if len(segments) != len(frames) or not segments:
        raise ValueError(f"need one frame per segment (>= 1), got {len(segments)} and {len(frames)}")
    if n < 2:
        raise ValueError(f"need at least 2 phase steps, got n={n}")
    ref_q = segments[0].quaternions[0]
    feats = []
    for s in segments:
        q = quat_align(quat_make_continuous(s.quaternions), ref_q)
        feats.append(torch.cat([s.positions, q, s.wrench], dim=-1))
    if cfg.dtw and len(segments) > 1:
        local = [to_f64_pose(f).to_local(s.positions) for s, f in zip(segments, frames, strict=True)]
        band = None
        if cfg.band is not None:
            band = max(1, int(round(cfg.band * max(x.shape[0] for x in local))))
        backend = cfg.backend
        ref = local[dtw_medoid(local, band=band, backend=backend)]  # type: ignore[arg-type]
        warped, _ = dtw_align(local, ref, features=feats, band=band, backend=backend)  # type: ignore[arg-type]
        out = resample(warped, n)
    else:
        out = torch.stack([resample(f, n) for f in feats])
    q = out[..., 3:7]
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    t = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
    return AlignedPhase(t, out[..., :3].contiguous(), q.contiguous(), out[..., 7:13].contiguous())
