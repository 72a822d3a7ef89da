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
  With a band only the band's columns are computed. Memory: ``O(M T R)`` float64 accumulated costs
  plus ``O(M T W)`` int64 run starts (``W`` the band width).
* ``"tslearn"`` -- tslearn's numba-compiled ``dtw_path``, one call per demonstration, the demos run
  in parallel threads (its kernels release the GIL); CPU only.

``backend="auto"`` picks tslearn for CPU tensors when it is installed (on the 2-core benchmark machine
it was about 2x faster than the torch programme, whose ~10 small tensor ops per row are bound by
per-op overhead; see ``benchmarks/RESULTS.md``) and the torch programme otherwise (GPU tensors, where
the per-row ops are batched over all demos, or no tslearn). tslearn compiles its kernel with numba on
the first call of a process (several seconds); the torch programme has no such start-up cost, so for a
single small alignment ``backend="torch"`` returns sooner.

The cost returned by :func:`dtw` is recomputed along the path from the inputs, so it carries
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

__all__ = ["DTWResult", "dtw", "dtw_align", "dtw_medoid", "soft_dtw", "warp_to_reference"]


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
    valid = torch.arange(X.shape[1], device=X.device)[None, :] < torch.tensor(lens, device=X.device)[:, None]
    bad = (~torch.isfinite(X)).any(-1) & valid  # padding beyond a demo's length is not checked
    if bool(bad.any()):
        m = int(bad.any(1).nonzero()[0, 0])
        raise ValueError(
            f"demos[{m}] contains NaN or inf values ({int(bad[m].sum())} time steps); clean them first"
        )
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

    # Columns computed per row: the union over demos of their Sakoe-Chiba windows (all of them without a
    # band). Demos whose own window is narrower than the union (unequal lengths) are masked inside it.
    if band is None:
        c_lo = [0] * T
        c_hi = [R - 1] * T
        invalid: torch.Tensor | None = None
    else:
        lo, hi = _band_offsets(lens, R, band)
        c_lo = [max(0, i + min(lo)) for i in range(T)]
        c_hi = [min(R - 1, i + max(hi)) for i in range(T)]
        invalid = None
        if len(set(lo)) > 1 or len(set(hi)) > 1:
            diff = torch.arange(R, device=dev)[None, None, :] - torch.arange(T, device=dev)[None, :, None]
            lo_t = torch.tensor(lo, device=dev)[:, None, None]
            hi_t = torch.tensor(hi, device=dev)[:, None, None]
            invalid = ((diff < lo_t) | (diff > hi_t)).transpose(0, 1).contiguous()  # (T, M, R)

    # time-major layouts: every per-row slice below is a contiguous block over (M, columns)
    Xt = Xc.transpose(0, 1).contiguous()  # (T, M, D)
    xn2t = xn2.T.contiguous()  # (T, M)
    S = torch.zeros(chunk, M, R + 1, dtype=dt, device=dev)  # S[..., 0] = 0: exclusive / inclusive views
    G = torch.empty(T + 1, M, R + 1, dtype=dt, device=dev)  # accumulated cost, padded: G[i+1, :, j+1]
    G[0] = inf
    G[0, :, 0] = 0.0  # g(-1, -1) = 0
    G[1:, :, 0] = inf  # g(i, -1)
    Ks: list[torch.Tensor] = []  # per row: start column (relative to c_lo) of the horizontal run
    for c0 in range(0, T, chunk):
        n = min(T, c0 + chunk) - c0
        # ||x - r||^2 = |x|^2 + |r|^2 - 2 x.r as one GEMM over the chunk (data centred on the reference)
        C = torch.addmm(rn2, Xt[c0 : c0 + n].reshape(n * M, D), rT, alpha=-2.0).view(n, M, R)
        C.add_(xn2t[c0 : c0 + n, :, None]).clamp_min_(0.0)
        torch.cumsum(C, dim=-1, out=S[:n, :, 1:])
        for ii in range(n):
            i = c0 + ii
            a, b = c_lo[i], c_hi[i] + 1  # real columns [a, b)
            prev = G[i]
            u = torch.minimum(prev[:, a:b], prev[:, a + 1 : b + 1])  # min(g(i-1, j-1), g(i-1, j))
            if invalid is not None:
                u.masked_fill_(invalid[i, :, a:b], inf)
            u.sub_(S[ii, :, a:b])
            mv, k_rel = torch.cummin(u, dim=-1)
            Ks.append(k_rel)
            cur = G[i + 1]
            torch.add(mv, S[ii, :, a + 1 : b + 1], out=cur[:, a + 1 : b + 1])
            if invalid is not None:
                cur[:, a + 1 : b + 1].masked_fill_(invalid[i, :, a:b], inf)
            # the next row and the backtrack read one cell beyond each end of this window
            if a > 0:
                cur[:, a] = inf
            if b < R:
                cur[:, b + 1] = inf
    # backtrack: one step per row; the row's run is [k, j], entered diagonally if g(i-1, k-1) <= g(i-1, k)
    ends = torch.empty(T, M, 1, dtype=torch.long, device=dev)  # end column of each row's run
    starts = torch.empty(T, M, 1, dtype=torch.long, device=dev)
    ends[T - 1] = R - 1
    two = torch.arange(2, device=dev)[None, :]
    varying = any(L != T for L in lens)
    lens_t = torch.tensor(lens, device=dev)[:, None]
    for i in range(T - 1, -1, -1):
        j = ends[i]
        a, b = c_lo[i], c_hi[i]
        if varying:  # demo m starts its backtrack at row L_m - 1; rows beyond are padding
            j.copy_(torch.where(lens_t == i + 1, R - 1, j.clamp(a, b)))
        k = starts[i]
        torch.gather(Ks[i], 1, j - a if a else j, out=k)
        if a:
            k.add_(a)
        if i > 0:
            v = G[i].gather(1, k + two)  # padded: [g(i-1, k-1), g(i-1, k)]
            torch.add(k - 1, v[:, :1] > v[:, 1:], out=ends[i - 1])  # k - 1 (diagonal) or k (up)
    return starts.squeeze(-1).T, ends.squeeze(-1).T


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


def dtw_medoid(
    demos: ArrayLike | Sequence[ArrayLike],
    *,
    band: int | None = None,
    lengths: ArrayLike | None = None,
    backend: Backend = "auto",
) -> int:
    """Index of the demonstration with the least total DTW cost to all others (a reference template).

    Seed 001 aligns all demonstrations to one template before fitting; the medoid is a robust choice
    (it is never an outlier). ``M`` batched :func:`dtw` calls (one per candidate reference).
    """
    X, lens = _as_demos(demos, lengths)
    totals = torch.stack(
        [
            dtw(X, X[m, : lens[m]], band=band, lengths=lens, backend=backend).cost_sq.sum()
            for m in range(len(lens))
        ]
    )
    return int(totals.argmin())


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
