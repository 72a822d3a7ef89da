"""Fit the mixture of one policy component from its :class:`ModelSelectionConfig`."""

from __future__ import annotations

from torch import Tensor

from lfd_torch.mixtures import GMM, TPGMM, SelectionResult, select_gmm, select_tpgmm
from lfd_torch.policies.config import ModelSelectionConfig


def fit_mixture(data: Tensor, sel: ModelSelectionConfig) -> tuple[GMM | TPGMM, SelectionResult | None]:
    """A GMM on ``data`` (N, D), or a TP-GMM on data seen from frames (J, N, D).

    K is ``sel.k`` when set, otherwise chosen by BIC over the candidates ``sel.ks`` that do not
    exceed N (one batched sweep, seed 000 sec. 3.3).

    :return: the fitted model and the sweep's :class:`SelectionResult` (None for a fixed K).
    """
    common = dict(n_init=sel.n_init, reg_covar=sel.reg_covar, max_iter=sel.max_iter, seed=sel.seed)
    frames = data.ndim == 3
    if sel.k is None:
        ks = [k for k in sel.ks if k <= data.shape[-2]]
        select = select_tpgmm if frames else select_gmm
        res = select(data, ks=ks, progress=False, **common)  # type: ignore[arg-type]
        return res.model, res
    cls = TPGMM if frames else GMM
    return cls(n_components=int(sel.k), **common).fit(data), None  # type: ignore[arg-type]
