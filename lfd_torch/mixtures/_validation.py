"""Input checks shared by the mixture models: conversion to tensors and errors that name the problem."""

from __future__ import annotations

import operator
from collections.abc import Iterable, Sequence

import numpy as np
import torch

ArrayLike = torch.Tensor | np.ndarray | Sequence[float]


def as_float_tensor(
    x: ArrayLike,
    name: str,
    *,
    like: torch.Tensor | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """Convert ``x`` to a floating tensor without leaving torch for tensors that already are.

    numpy arrays keep their float dtype (float64 stays float64); integer input becomes float64 (or
    ``like``'s dtype). When ``like`` is given, the result follows its device and dtype.

    :raises ValueError: naming ``name`` when nested sequences are ragged (batch members or rows of
        different lengths) or the values are not numbers.
    """
    if isinstance(x, torch.Tensor):
        t = x
    else:
        try:
            arr = np.asarray(x)
        except ValueError as err:
            if "inhomogeneous" not in str(err):
                raise
            arr = np.empty(0, dtype=object)  # reported as ragged below
        if arr.dtype == object:
            raise ValueError(
                f"{name} is ragged: every batch member and every row must have the same shape, got "
                f"members of shapes {_member_shapes(x)}; fit data sets of different lengths one at a "
                f"time, or resample them to one length first"
            )
        if arr.dtype.kind not in "biuf":
            raise ValueError(f"{name} must be numeric, got values of dtype {arr.dtype}")
        t = torch.as_tensor(arr)
    if like is not None:
        t = t.to(device=like.device, dtype=like.dtype)
    elif dtype is not None:
        t = t.to(dtype=dtype)
    elif not t.is_floating_point():
        t = t.to(torch.float64)
    return t


def _member_shapes(x: object) -> list[object]:
    """Shapes of the top-level members of a nested sequence (for the ragged-input message)."""
    shapes: list[object] = []
    for member in x if isinstance(x, Iterable) else []:
        try:
            shapes.append(tuple(np.shape(member)))
        except ValueError:
            shapes.append("ragged")
    return shapes


def check_finite(x: torch.Tensor, name: str) -> None:
    """Raise ``ValueError`` if ``x`` holds NaN or inf."""
    if not bool(torch.isfinite(x).all()):
        n_bad = int((~torch.isfinite(x)).sum())
        raise ValueError(f"{name} contains {n_bad} NaN or inf value(s); clean or drop them before fitting")


def check_ndim(x: torch.Tensor, name: str, allowed: Sequence[int], expected: str) -> None:
    """Raise ``ValueError`` unless ``x.ndim`` is one of ``allowed``; ``expected`` spells the shapes."""
    if x.ndim not in allowed:
        raise ValueError(f"{name} must have shape {expected}, got {tuple(x.shape)}")


def _index(d: object, name: str) -> int:
    """``d`` as a Python int if it is an integer index (int, numpy integer, 0-d integer tensor)."""
    is_bool = isinstance(d, (bool, np.bool_)) or (isinstance(d, torch.Tensor) and d.dtype == torch.bool)
    try:
        if is_bool:
            raise TypeError
        return operator.index(d)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{name} must hold integer indices, got {d!r} ({type(d).__name__})") from None


def check_batch(x: torch.Tensor, n_models: int, name: str, shared: str) -> None:
    """Raise ``ValueError`` unless batched input ``x`` (B', ...) has the model's batch B' = B.

    :param shared: the unbatched shape that is shared by all models (named in the message).
    """
    if x.shape[0] != n_models:
        raise ValueError(
            f"{name} has a batch of {x.shape[0]} but the model has B={n_models}; pass B={n_models} "
            f"members, or {shared} to use the same input for every model"
        )


def check_dims(dims: Sequence[int], n_dims: int, name: str) -> list[int]:
    """Validate an index list into ``n_dims`` features: integers (no floats or bools: ``0.9`` is not
    an index), non-empty, in range, no repeats. Negative indices count from the end.

    :param dims: a sequence of integers, or a 1-D integer array / tensor.
    :return: the indices as non-negative Python ints.
    """
    if isinstance(dims, (str, bytes)) or not isinstance(dims, Iterable) or getattr(dims, "ndim", 1) != 1:
        raise ValueError(f"{name} must be a sequence of integer indices such as [0], got {dims!r}")
    out = [_index(d, name) for d in dims]
    if len(out) == 0:
        raise ValueError(f"{name} must name at least one dimension")
    if len(set(out)) != len(out):
        raise ValueError(f"{name} has repeated dimensions: {out}")
    bad = [d for d in out if not -n_dims <= d < n_dims]
    if bad:
        raise ValueError(f"{name} {bad} out of range for data with {n_dims} dimensions")
    return [d % n_dims for d in out]
