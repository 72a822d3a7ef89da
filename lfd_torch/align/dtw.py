r"""Dynamic time warping of ``M`` multi-dimensional demonstrations to one reference (seed 000 sec. 3.1,
seed 001 sec. II-B, Algorithm 1 line 1).

Definitions (identical to tslearn's ``dtw_path``, against which the tests check cost and path):

* local cost: squared Euclidean distance ``c(i, j) = ||x_i - r_j||^2``;
* accumulated cost ``g(i, j) = c(i, j) + min(g(i-1, j-1), g(i-1, j), g(i, j-1))``, ``g(-1, -1) = 0``;
* returned cost: ``sqrt(g(T-1, R-1))`` (``cost``) and ``g(T-1, R-1)`` (``cost_sq``);
* path: from ``(0, 0)`` to ``(T-1, R-1)``, backtracked with ties resolved in the order diagonal, then
  ``(i-1, j)``, then ``(i, j-1)``;
* optional Sakoe-Chiba band of radius ``band`` (tslearn's definition, which widens by ``|T - R|`` for
  unequal lengths so that the end cell stays reachable).

Two back ends compute the same thing:

* ``"torch"`` -- a batched dynamic programme over all ``M`` demonstrations at once, row by row: along a
  row the recurrence ``g_j = min(u_j, g_{j-1}) + c_j`` (``u_j = min(g(i-1, j-1), g(i-1, j))``) is a
  (min, +) linear recurrence solved exactly by ``g = S + cummin(u - S_excl)`` with ``S`` the row's
  cumulative cost, so one row costs a handful of tensor ops and the backtrack is one gather per row.
  Runs on any device, handles different demo lengths in one batch, float64 internally.
  Memory: ``O(M T R)`` (int32 + bool).
* ``"tslearn"`` -- tslearn's numba-compiled ``dtw_path``, one call per demonstration, the demos run
  in parallel threads (its kernels release the GIL); CPU only.

``backend="auto"`` picks tslearn for CPU tensors when it is installed (it was faster on the 2-core
benchmark machine, see ``benchmarks/RESULTS.md``) and the torch programme otherwise (GPU, or no
tslearn). The cost returned by :func:`dtw` is recomputed along the path from the inputs, so it carries
gradients w.r.t. the demonstrations and the reference (a sub-gradient of DTW); :func:`soft_dtw` is the
smooth alternative (Cuturi & Blondel 2017).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch

from lfd_torch.geometry._checks import ArrayLike, as_tensor, check_finite

Backend = Literal["auto", "torch", "tslearn"]

__all__ = ["DTWResult", "dtw", "dtw_align", "soft_dtw", "warp_to_reference"]


@dataclass
class DTWResult:
    """Result of :func:`dtw` for ``M`` demonstrations against a reference of length ``R``.

    :ivar cost: ``(M,)`` DTW distance ``sqrt(g(T_m - 1, R - 1))`` (tslearn's convention).
    :ivar cost_sq: ``(M,)`` accumulated squared-Euclidean cost along the path (differentiable).
    :ivar paths: ``M`` long tensors of shape ``(L_m, 2)``: pairs ``(demo index, reference index)``.
    :ivar lengths: ``(M,)`` demonstration lengths.
    :ivar reference_length: ``R``.
    """

    cost: torch.Tensor
    cost_sq: torch.Tensor
    paths: list[torch.Tensor]
    lengths: torch.Tensor
    reference_length: int


# --------------------------------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------------------------------


def _as_demos(
    demos: ArrayLike | Sequence[ArrayLike], lengths: ArrayLike | None
) -> tuple[torch.Tensor, list[int]]:
    """Return padded demos ``(M, T, D)`` and their lengths."""
    if isinstance(demos, (list, tuple)) and len(demos) > 0 and not isinstance(demos[0], (int, float)):
        items = [as_tensor(d, f"demos[{m}]") for m, d in enumerate(demos)]
        first = items[0]
        items = [d.to(device=first.device, dtype=first.dtype) for d in items]
        for m, d in enumerate(items):
            if d.ndim != 2 or d.shape[0] == 0:
                raise ValueError(f"demos[{m}] must have shape (T_m, D) with T_m >= 1, got {tuple(d.shape)}")
            if d.shape[1] != first.shape[1]:
                raise ValueError(
                    f"all demos must share D = {first.shape[1]} features; "
                    f"demos[{m}] has shape {tuple(d.shape)}"
                )
        if lengths is not None:
            raise ValueError("lengths is only for a padded (M, T, D) tensor; a list carries its own lengths")
        lens = [d.shape[0] for d in items]
        X = first.new_zeros(len(items), max(lens), first.shape[1])
        for m, d in enumerate(items):
            X[m, : d.shape[0]] = d
        return X, lens
    X = as_tensor(demos, "demos")
    if X.ndim == 2:
        X = X.unsqueeze(0)
    if X.ndim != 3 or X.shape[1] == 0:
        raise ValueError(
            f"demos must have shape (M, T, D), (T, D) or be a list of (T_m, D) arrays, got {tuple(X.shape)}"
        )
    M, T, _ = X.shape
    if lengths is None:
        return X, [T] * M
    lens_t = torch.as_tensor(np.asarray(lengths.cpu() if isinstance(lengths, torch.Tensor) else lengths))
    lens = [int(v) for v in lens_t.reshape(-1).tolist()]
    if len(lens) != M or any(not 1 <= v <= T for v in lens):
        raise ValueError(
            f"lengths must hold {M} integers in [1, {T}] for demos of shape {tuple(X.shape)}, got {lens}"
        )
    return X, lens


def _check_inputs(X: torch.Tensor, lens: list[int], reference: ArrayLike) -> torch.Tensor:
    ref = as_tensor(reference, "reference", like=X)
    if ref.ndim != 2 or ref.shape[0] == 0:
        raise ValueError(f"reference must have shape (R, D) with R >= 1, got {tuple(ref.shape)}")
    if ref.shape[1] != X.shape[2]:
        raise ValueError(
            f"reference has D = {ref.shape[1]} features but the demos have D = {X.shape[2]} "
            f"(demos {tuple(X.shape)}, reference {tuple(ref.shape)})"
        )
    for m, L in enumerate(lens):
        check_finite(X[m, :L], f"demos[{m}]")
    check_finite(ref, "reference")
    return ref


def _band_offsets(lens: list[int], R: int, band: int) -> tuple[list[int], list[int]]:
    """Per demo the allowed range ``lo <= j - i <= hi`` of tslearn's Sakoe-Chiba mask."""
    lo, hi = [], []
    for L in lens:
        if L <= R:
            lo.append(-band)
            hi.append(R - L + band)
        else:
            lo.append(-(L - R) - band)
            hi.append(band)
    return lo, hi


# --------------------------------------------------------------------------------------------------
# torch back end
# --------------------------------------------------------------------------------------------------


@torch.no_grad()
def _dtw_torch(
    X: torch.Tensor, lens: list[int], ref: torch.Tensor, band: int | None, chunk: int = 64
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched row-wise DTW. Returns the path's per-row column segments ``starts, ends`` (M, T)."""
    M, T, D = X.shape
    R = ref.shape[0]
    dev = X.device
    dt = X.dtype if dev.type == "mps" else torch.float64  # exact ties / long rows need float64
    center = ref[0].to(dt)  # a data point: integer-valued data stays exact (ties resolved like tslearn)
    Xc = X.to(dt) - center
    rc = ref.to(dt) - center
    xn2 = Xc.square().sum(-1)  # (M, T)
    rn2 = rc.square().sum(-1)  # (R,)
    rT = rc.T.contiguous()  # (D, R)
    inf = float("inf")

    invalid: torch.Tensor | None = None
    if band is not None:
        lo, hi = _band_offsets(lens, R, band)
        diff = torch.arange(R, device=dev)[None, None, :] - torch.arange(T, device=dev)[None, :, None]
        lo_t = torch.tensor(lo, device=dev)[:, None, None]
        hi_t = torch.tensor(hi, device=dev)[:, None, None]
        invalid = (diff < lo_t) | (diff > hi_t)  # (M, T, R)

    S = torch.zeros(M, chunk, R + 1, dtype=dt, device=dev)  # S[..., 0] = 0: exclusive / inclusive views
    idx_dtype = torch.int16 if R < 2**15 else torch.int32
    K = torch.empty(M, T, R, dtype=idx_dtype, device=dev)  # run start of the horizontal segment
    LE = torch.empty(M, T, R, dtype=torch.uint8, device=dev)  # 1: enter the row diagonally
    rows = torch.full((2, M, R + 1), inf, dtype=dt, device=dev)
    rows[0, :, 0] = 0.0  # g(-1, -1) = 0
    u = torch.empty(M, R, dtype=dt, device=dev)
    mv = torch.empty(M, R, dtype=dt, device=dev)
    kb = torch.empty(M, R, dtype=torch.long, device=dev)
    for c0 in range(0, T, chunk):
        n = min(T, c0 + chunk) - c0
        # ||x - r||^2 = |x|^2 + |r|^2 - 2 x.r as one GEMM over the chunk (data centred on the reference)
        C = torch.addmm(rn2, Xc[:, c0 : c0 + n].reshape(M * n, D), rT, alpha=-2.0).view(M, n, R)
        C.add_(xn2[:, c0 : c0 + n, None]).clamp_min_(0.0)
        torch.cumsum(C, dim=-1, out=S[:, :n, 1:])
        for ii in range(n):
            i = c0 + ii
            prev = rows[i % 2]
            cur = rows[(i + 1) % 2]
            a, b = prev[:, :-1], prev[:, 1:]  # g(i-1, j-1), g(i-1, j)
            torch.minimum(a, b, out=u)
            torch.le(a, b, out=LE[:, i])
            if invalid is not None:
                u.masked_fill_(invalid[:, i], inf)
            u.sub_(S[:, ii, :-1])
            torch.cummin(u, dim=-1, out=(mv, kb))
            K[:, i].copy_(kb)
            torch.add(mv, S[:, ii, 1:], out=cur[:, 1:])
            if invalid is not None:
                cur[:, 1:].masked_fill_(invalid[:, i], inf)
            if i == 0:
                prev[:, 0] = inf  # g(i, -1) = inf from now on
    lens_t = torch.tensor(lens, device=dev)
    j = torch.full((M, 1), R - 1, dtype=torch.long, device=dev)
    ends = torch.empty(M, T, dtype=torch.long, device=dev)
    varying = any(L != T for L in lens)
    for i in range(T - 1, -1, -1):
        if varying:
            j = torch.where((lens_t == i + 1)[:, None], R - 1, j)
        ends[:, i] = j[:, 0]
        k = K[:, i].gather(1, j).long()
        j = (k - LE[:, i].gather(1, k)).clamp_min_(0)  # clamp: padded rows / after (0, 0)
    starts = K.gather(2, ends[:, :, None]).squeeze(-1).long()
    return starts, ends


def _segments_to_paths(starts: torch.Tensor, ends: torch.Tensor, lens: list[int]) -> list[torch.Tensor]:
    """Expand per-row column segments ``[starts, ends]`` into ``(L, 2)`` index paths, vectorised."""
    M, T = starts.shape
    dev = starts.device
    valid = torch.arange(T, device=dev)[None, :] < torch.tensor(lens, device=dev)[:, None]
    counts = torch.where(valid, ends - starts + 1, 0).reshape(-1)
    flat_rows = torch.arange(T, device=dev).repeat(M)
    rows = torch.repeat_interleave(flat_rows, counts)
    seg_start = torch.repeat_interleave(starts.reshape(-1), counts)
    offsets = torch.cumsum(counts, 0) - counts
    within = torch.arange(rows.numel(), device=dev) - torch.repeat_interleave(offsets, counts)
    cols = seg_start + within
    pairs = torch.stack((rows, cols), dim=-1)
    per_demo = counts.reshape(M, T).sum(1).tolist()
    return list(torch.split(pairs, per_demo))


# --------------------------------------------------------------------------------------------------
# tslearn back end
# --------------------------------------------------------------------------------------------------


def _has_tslearn() -> bool:
    try:
        import tslearn.metrics  # noqa: F401
    except ImportError:
        return False
    return True


def _dtw_tslearn(
    X: torch.Tensor, lens: list[int], ref: torch.Tensor, band: int | None, n_jobs: int | None
) -> list[torch.Tensor]:
    from tslearn.metrics import dtw_path

    Xn = X.detach().cpu().to(torch.float64).numpy()
    rn = ref.detach().cpu().to(torch.float64).numpy()
    kw: dict[str, object] = {}
    if band is not None:
        kw = {"global_constraint": "sakoe_chiba", "sakoe_chiba_radius": band}

    def one(m: int) -> np.ndarray:
        p, _ = dtw_path(Xn[m, : lens[m]], rn, **kw)
        return np.asarray(p, dtype=np.int64)

    M = len(lens)
    workers = min(M, n_jobs if n_jobs is not None else (os.cpu_count() or 1))
    if workers > 1:
        # tslearn's kernels are numba-compiled with nogil=True: threads run them in parallel
        with ThreadPoolExecutor(max_workers=workers) as pool:
            raw = list(pool.map(one, range(M)))
    else:
        raw = [one(m) for m in range(M)]
    return [torch.as_tensor(p, device=X.device) for p in raw]


# --------------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------------


def _path_cost_sq(X: torch.Tensor, ref: torch.Tensor, paths: list[torch.Tensor]) -> torch.Tensor:
    """Differentiable ``sum_(i,j) in path ||x_i - r_j||^2`` for every demo, vectorised over all pairs."""
    M = X.shape[0]
    counts = torch.tensor([p.shape[0] for p in paths], device=X.device)
    allp = torch.cat(paths, 0)
    demo = torch.repeat_interleave(torch.arange(M, device=X.device), counts)
    d = (X[demo, allp[:, 0]] - ref[allp[:, 1]]).square().sum(-1)
    return torch.zeros(M, dtype=X.dtype, device=X.device).index_add(0, demo, d)


def dtw(
    demos: ArrayLike | Sequence[ArrayLike],
    reference: ArrayLike,
    *,
    band: int | None = None,
    lengths: ArrayLike | None = None,
    backend: Backend = "auto",
    n_jobs: int | None = None,
) -> DTWResult:
    r"""DTW cost and path of each demonstration against ``reference`` (definitions in the module notes).

    :param demos: ``(M, T, D)`` (optionally padded, with ``lengths``), a single ``(T, D)`` or a list of
        ``(T_m, D)`` arrays of different lengths.
    :param reference: ``(R, D)``, e.g. one demonstration or their mean after a first alignment.
    :param band: Sakoe-Chiba radius (in samples), ``None`` for the full matrix.
    :param lengths: ``(M,)`` valid lengths of a padded ``(M, T, D)`` tensor.
    :param backend: ``"auto"``, ``"torch"`` or ``"tslearn"``.
    :param n_jobs: threads for the tslearn back end (demos in parallel; default: all cores).
    :return: :class:`DTWResult`; ``cost`` / ``cost_sq`` are differentiable w.r.t. demos and reference.
    """
    X, lens = _as_demos(demos, lengths)
    ref = _check_inputs(X, lens, reference)
    if band is not None and (int(band) != band or band < 0):
        raise ValueError(f"band must be a non-negative integer radius or None, got {band!r}")
    band = None if band is None else int(band)
    if backend == "auto":
        backend = "tslearn" if X.device.type == "cpu" and _has_tslearn() else "torch"
    if backend == "torch":
        starts, ends = _dtw_torch(X, lens, ref, band)
        paths = _segments_to_paths(starts, ends, lens)
    elif backend == "tslearn":
        if not _has_tslearn():
            raise ImportError("backend='tslearn' needs tslearn (pip install tslearn==0.10.0)")
        paths = _dtw_tslearn(X, lens, ref, band, n_jobs)
    else:
        raise ValueError(f"backend must be 'auto', 'torch' or 'tslearn', got {backend!r}")
    cost_sq = _path_cost_sq(X, ref, paths)
    return DTWResult(
        cost=cost_sq.clamp_min(0).sqrt(),
        cost_sq=cost_sq,
        paths=paths,
        lengths=torch.tensor(lens, device=X.device),
        reference_length=ref.shape[0],
    )


def warp_to_reference(
    demos: ArrayLike | Sequence[ArrayLike],
    paths: Sequence[torch.Tensor],
    reference_length: int,
    *,
    lengths: ArrayLike | None = None,
) -> torch.Tensor:
    """Put each demonstration on the reference's time axis along its DTW path.

    Every reference step ``j`` takes the mean of the demo samples matched to it (at least one, since a
    DTW path covers every ``j``). Vectorised over demos and pairs with one ``index_add``.

    :param demos: as in :func:`dtw` (any features, e.g. the full state, not only those aligned on).
    :param paths: the ``(L_m, 2)`` paths of :func:`dtw`.
    :return: ``(M, R, D)`` aligned demonstrations; differentiable w.r.t. the demos.
    """
    X, lens = _as_demos(demos, lengths)
    M, _, D = X.shape
    R = int(reference_length)
    if len(paths) != M:
        raise ValueError(f"got {len(paths)} paths for {M} demonstrations")
    counts = torch.tensor([p.shape[0] for p in paths], device=X.device)
    allp = torch.cat([p.to(X.device) for p in paths], 0)
    if allp.numel() and (int(allp[:, 1].max()) >= R or int(allp[:, 1].min()) < 0):
        raise ValueError(f"paths index reference steps outside [0, {R})")
    demo = torch.repeat_interleave(torch.arange(M, device=X.device), counts)
    target = demo * R + allp[:, 1]
    sums = X.new_zeros(M * R, D).index_add(0, target, X[demo, allp[:, 0]])
    n = X.new_zeros(M * R).index_add(0, target, torch.ones_like(target, dtype=X.dtype))
    return (sums / n.clamp_min(1)[:, None]).reshape(M, R, D)


def dtw_align(
    demos: ArrayLike | Sequence[ArrayLike],
    reference: ArrayLike,
    *,
    features: ArrayLike | Sequence[ArrayLike] | None = None,
    band: int | None = None,
    lengths: ArrayLike | None = None,
    backend: Backend = "auto",
    n_jobs: int | None = None,
) -> tuple[torch.Tensor, DTWResult]:
    """Align demonstrations to ``reference`` by DTW and resample them onto its ``R`` steps.

    :param demos: what DTW compares (e.g. positions), as in :func:`dtw`.
    :param reference: ``(R, D)``.
    :param features: optional data to warp instead of ``demos`` (same lengths, any width), e.g. the full
        pose + wrench while aligning on position only.
    :return: ``(aligned (M, R, D'), result)``.
    """
    res = dtw(demos, reference, band=band, lengths=lengths, backend=backend, n_jobs=n_jobs)
    src = demos if features is None else features
    return warp_to_reference(src, res.paths, res.reference_length, lengths=lengths), res


def soft_dtw(
    demos: ArrayLike | Sequence[ArrayLike],
    reference: ArrayLike,
    *,
    gamma: float = 1.0,
    lengths: ArrayLike | None = None,
) -> torch.Tensor:
    r"""Soft-DTW value (Cuturi & Blondel 2017) of each demo against ``reference``, differentiable.

    ``g(i, j) = c(i, j) + softmin_gamma(g(i-1, j-1), g(i-1, j), g(i, j-1))`` with
    ``softmin_gamma(a) = -gamma log sum exp(-a / gamma)`` and squared-Euclidean ``c`` (tslearn's
    ``soft_dtw``). Rows are computed with the same exact row trick as the hard DP, in the log semiring:
    ``g_row = S - gamma * logcumsumexp((S_excl - u) / gamma)``. Autograd keeps ``O(M T R)`` memory.

    :return: ``(M,)`` values (they tend to the DTW ``cost_sq`` as ``gamma -> 0``; may be negative).
    """
    if not gamma > 0:
        raise ValueError(f"gamma must be > 0, got {gamma!r}")
    X, lens = _as_demos(demos, lengths)
    ref = _check_inputs(X, lens, reference)
    M, T, _ = X.shape
    R = ref.shape[0]
    big = 1e30  # finite "infinity" for unreachable cells: keeps values and gradients NaN-free
    C = (X.unsqueeze(2) - ref.unsqueeze(0).unsqueeze(0)).square().sum(-1)  # (M, T, R)
    S = torch.cumsum(C, dim=-1)
    S_ex = S - C
    prev = torch.cat((X.new_zeros(M, 1), X.new_full((M, R), big)), dim=1)  # g(-1, -1..R-1)
    out = []
    for i in range(T):
        a, b = prev[:, :-1], prev[:, 1:]
        u = -gamma * torch.logaddexp(-a / gamma, -b / gamma)
        row = S[:, i] - gamma * torch.logcumsumexp((S_ex[:, i] - u) / gamma, dim=-1)
        prev = torch.cat((X.new_full((M, 1), big), row), dim=1)
        out.append(row[:, -1])
    ends = torch.stack(out, dim=1)  # (M, T): g(i, R-1)
    return ends[torch.arange(M, device=X.device), torch.tensor(lens, device=X.device) - 1]
