"""Fit the mixture of one policy component from its :class:`ModelSelectionConfig`."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from lfd_torch.mixtures import GMM, TPGMM, SelectionResult, select_gmm, select_tpgmm
from lfd_torch.policies.config import ModelSelectionConfig


def demo_groups(counts: list[int] | tuple[int, ...], device: torch.device | None = None) -> Tensor:
    """Demonstration label of every point, ``(sum(counts),)`` int64, for data stacked demo by demo
    (``counts[m]`` points of demonstration ``m``)."""
    return torch.repeat_interleave(
        torch.arange(len(counts), device=device), torch.as_tensor(list(counts), device=device)
    )


def fit_mixture(
    data: Tensor, sel: ModelSelectionConfig, groups: Tensor | None = None
) -> tuple[GMM | TPGMM, SelectionResult | None]:
    """A GMM on ``data`` (N, D), or a TP-GMM on data seen from frames (J, N, D).

    K is ``sel.k`` when set, otherwise chosen by ``sel.criterion`` over the candidates ``sel.ks`` that
    the data allow (one batched sweep, seed 000 sec. 3.3): K <= N for ``"bic"`` / ``"aic"``, K <= the
    points left when the largest demonstration is held out for ``"heldout"``.

    :param groups: ``(N,)`` demonstration label of every point (:func:`demo_groups`); needed by
        ``"heldout"``, and given, the held-out scores are reported with the other criteria too.
    :return: the fitted model and the sweep's :class:`SelectionResult` (None for a fixed K).
    """
    common = dict(n_init=sel.n_init, reg_covar=sel.reg_covar, max_iter=sel.max_iter, seed=sel.seed)
    frames = data.ndim == 3
    if sel.k is None:
        n = data.shape[-2]
        limit = n
        if sel.criterion == "heldout":
            if groups is None:
                raise ValueError("criterion='heldout' needs the demonstration of every point (groups)")
            limit = n - int(torch.unique(groups, return_counts=True)[1].max())
        ks = [k for k in sel.ks if k <= limit]
        if not ks:
            raise ValueError(
                f"no candidate K in ks={list(sel.ks)} fits the data: at most {limit} components "
                f"({sel.criterion}, N={n} points)"
            )
        select = select_tpgmm if frames else select_gmm
        res = select(
            data,
            ks=ks,
            criterion=sel.criterion,  # type: ignore[arg-type]
            progress=False,
            groups=groups if sel.criterion == "heldout" else None,
            **common,  # type: ignore[arg-type]
        )
        return res.model, res
    cls = TPGMM if frames else GMM
    return cls(n_components=int(sel.k), **common).fit(data), None  # type: ignore[arg-type]


def selection_info(key: str, selection: SelectionResult | None) -> dict[str, Any]:
    """What a policy's ``fit_info`` reports of one K sweep: ``criterion_<key>`` and the per-K values
    ``bic_<key>`` (and ``heldout_<key>`` when computed), ``{K: value}``; ``{}`` for a fixed K.
    (``key=""`` gives the bare names ``criterion``, ``bic``, ``heldout``.)"""
    if selection is None:
        return {}
    sfx = f"_{key}" if key else ""
    out: dict[str, Any] = {
        f"criterion{sfx}": selection.criterion,
        f"bic{sfx}": dict(zip(selection.ks, selection.bic.tolist(), strict=True)),
    }
    if selection.heldout is not None:
        out[f"heldout{sfx}"] = dict(zip(selection.ks, selection.heldout.tolist(), strict=True))
    return out
