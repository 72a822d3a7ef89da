"""Exact dataset statistics in LeRobot's ``meta/stats.json`` layout.

lerobot 0.4.4 computes per-episode quantiles from 5000-bin histograms and merges episodes by averaging
their quantiles weighted by frame count (``aggregate_feature_stats``; upstream issue #4156): the merged
``q01 .. q99`` are not quantiles of the dataset (e.g. two episodes over [0, 1] and [10, 11] get a median
of ~5.5, where no data lies). Its ``std`` comes from ``E[x^2] - E[x]^2`` accumulated in the data's float32,
which cancels badly for large offsets. This module recomputes everything over all frames at once, in
float64: ``min``, ``max`` (in the feature's dtype), ``mean``, ``std`` (population, ``ddof=0`` as lerobot),
``count`` and the quantiles ``q01, q10, q50, q90, q99`` by :func:`numpy.quantile` (linear interpolation).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["QUANTILES", "feature_stats", "dataset_stats"]

#: lerobot's default quantiles and their keys.
QUANTILES: dict[str, float] = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def feature_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """Statistics of one feature over ``N`` frames.

    :param values: ``(N,)`` for a scalar feature or ``(N, *shape)`` for a vector / array one (``N >= 1``).
    :return: ``{"min", "max", "mean", "std", "count", "q01", ...}``, reduced over the ``N`` frames: each
        ``(1,)`` for a scalar feature, ``shape`` otherwise; ``count`` is ``(1,)``. ``min`` / ``max`` keep
        the feature's dtype.
    """
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim < 2 or values.shape[0] < 1:
        raise ValueError(f"feature_stats: expected (N,) or (N, ...) with N >= 1, got {values.shape}")
    x = values.astype(np.float64)
    out: dict[str, np.ndarray] = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": x.mean(axis=0),
        "std": x.std(axis=0),
        "count": np.array([values.shape[0]], dtype=np.int64),
    }
    qs = np.quantile(x, list(QUANTILES.values()), axis=0)
    for i, key in enumerate(QUANTILES):
        out[key] = qs[i]
    return out


def dataset_stats(columns: Mapping[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """:func:`feature_stats` for every column ``name -> (N,) or (N, ...)`` array."""
    return {name: feature_stats(np.asarray(v)) for name, v in columns.items()}
