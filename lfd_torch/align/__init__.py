"""Temporal alignment of demonstrations: DTW (batched torch or tslearn), soft-DTW, resampling to N
points, and the phase / decaying variables used as GMR queries."""

from lfd_torch.align.dtw import DTWResult, dtw, dtw_align, dtw_medoid, soft_dtw, warp_to_reference
from lfd_torch.align.phase import (
    DEFAULT_ALPHA,
    decaying_variable,
    phase,
    phase_from_decaying,
    phase_from_times,
)
from lfd_torch.align.resample import resample, resample_quaternions

__all__ = [
    "DEFAULT_ALPHA",
    "DTWResult",
    "decaying_variable",
    "dtw",
    "dtw_align",
    "dtw_medoid",
    "phase",
    "phase_from_decaying",
    "phase_from_times",
    "resample",
    "resample_quaternions",
    "soft_dtw",
    "warp_to_reference",
]
