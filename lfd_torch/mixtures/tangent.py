r"""Tangent-space (S^3) Gaussian mixture: orientation regressed from position (seed 000 sec. 2.2.2, eq. 5-7).

The demonstrated unit quaternions ``q`` are mapped to the tangent space of an auxiliary quaternion
``q_a`` (the goal or pre-assembly orientation), a GMM is fitted on the joint vector
``phi = [xi, eta]`` (``xi``: the query, e.g. the position in the goal frame; ``eta = log_{q_a}(q)``),
and GMR conditions on ``xi`` to give ``eta_hat`` and its covariance, mapped back to
``q_hat = exp_{q_a}(eta_hat)`` (eq. 7).

Tangent forms (see :mod:`lfd_torch.geometry.quaternion`):

* ``form="world"`` -- the paper's ``eta = log(q * conj(q_a))``, ``q_hat = exp(eta_hat) * q_a``: ``eta``
  and its covariance live on world axes; a policy reproduced with a *rotated* goal keeps world-frame
  offsets, which is only right when the goal orientation never changes.
* ``form="frame"`` (default) -- ``eta = log(conj(q_a) * q)``, ``q_hat = q_a * exp(eta_hat)``: ``eta`` lives
  on the goal frame's axes, so passing a new ``q_a`` at prediction time rotates the whole orientation
  profile with the goal (the generalisation TP-GMM gives positions).

The two agree exactly when the goal orientation at prediction equals the one used for fitting and the
GMM is rotation-equivariant; with ``reg_scale="variance"`` (a per-axis floor) and k-means++ seeding
they agree up to the regulariser. Both are selectable; policies should say which one they use.

The log map uses the half-angle convention (``||eta|| = theta / 2``) and is valid for orientations within
``pi`` of ``q_a``; demonstrations should stay well inside that (they do in assembly: a few tens of
degrees). The returned covariance is that of ``eta`` (half-angle units) on the axes named above; double
it (times 4 for the covariance) for rotation-vector units.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from typing import Any, NamedTuple

import torch

from lfd_torch.geometry.quaternion import TangentForm, exp_map, log_map, quat_mean
from lfd_torch.mixtures._fitting import RegScale
from lfd_torch.mixtures._validation import ArrayLike, as_float_tensor, check_finite, check_ndim
from lfd_torch.mixtures.base import load_state, save_state
from lfd_torch.mixtures.gmm import GMM
from lfd_torch.mixtures.gmr import CovarianceForm

__all__ = ["TangentGMM", "TangentPrediction"]

_FORMAT = "lfd_torch.TangentGMM/1"


class TangentPrediction(NamedTuple):
    """Output of :meth:`TangentGMM.predict` for ``M`` queries.

    :ivar quaternion: ``(M, 4)`` predicted unit quaternions ``q_hat = exp_{q_a}(eta_hat)``.
    :ivar tangent: ``(M, 3)`` conditional mean ``eta_hat`` in the tangent space of ``q_a``.
    :ivar covariance: ``(M, 3, 3)`` conditional covariance of ``eta`` (same axes as ``tangent``).
    """

    quaternion: torch.Tensor
    tangent: torch.Tensor
    covariance: torch.Tensor


class TangentGMM:
    """GMM / GMR on ``[inputs, log_{q_a}(q)]`` with quaternion outputs (seed 000 eq. 5-7).

    :param n_components: K.
    :param form: ``"frame"`` (default, generalises to rotated goals) or ``"world"`` (the paper's eq. 5).
    :param reg_covar, max_iter, tol, n_init, seed, reg_scale: passed to :class:`~lfd_torch.mixtures.GMM`
        (``reg_scale="variance"`` floors each dimension, tangent ones included, relative to its spread).

    After :meth:`fit`: ``gmm`` (the fitted :class:`GMM` over ``n_inputs + 3`` dimensions), ``q_a``
    ``(4,)`` and ``n_inputs``.
    """

    def __init__(
        self,
        n_components: int = 1,
        *,
        form: TangentForm = "frame",
        reg_covar: float = 1e-6,
        max_iter: int = 100,
        tol: float = 1e-3,
        n_init: int = 1,
        seed: int = 0,
        reg_scale: RegScale = "variance",
    ) -> None:
        if form not in ("world", "frame"):
            raise ValueError(f"form must be 'world' or 'frame', got {form!r}")
        self.n_components = int(n_components)
        self.form: TangentForm = form
        self._gmm_kwargs: dict[str, Any] = {
            "reg_covar": reg_covar,
            "max_iter": max_iter,
            "tol": tol,
            "n_init": n_init,
            "seed": seed,
            "reg_scale": reg_scale,
        }
        self.gmm: GMM | None = None
        self.q_a: torch.Tensor | None = None
        self.n_inputs: int | None = None

    # ------------------------------------------------------------------ helpers
    def _inputs(self, x: ArrayLike, name: str, like: torch.Tensor | None = None) -> torch.Tensor:
        t = as_float_tensor(x, name, like=like)
        if t.ndim == 1:
            t = t.unsqueeze(-1)
        check_ndim(t, name, (2,), "(N, Din) (or (N,) for one input)")
        check_finite(t, name)
        return t

    def tangent(self, q: ArrayLike, q_a: ArrayLike | None = None) -> torch.Tensor:
        """``eta = log_{q_a}(q)`` in this model's form; ``q (..., 4) -> (..., 3)``."""
        qa = self._require_qa() if q_a is None else q_a
        return log_map(q, qa, form=self.form)

    def retract(self, eta: ArrayLike, q_a: ArrayLike | None = None) -> torch.Tensor:
        """``q = exp_{q_a}(eta)`` in this model's form; ``eta (..., 3) -> (..., 4)``."""
        qa = self._require_qa() if q_a is None else q_a
        return exp_map(eta, qa, form=self.form)

    def _require_qa(self) -> torch.Tensor:
        if self.q_a is None:
            raise RuntimeError("TangentGMM is not fitted: call fit() or from_gmm() first")
        return self.q_a

    def _require_fitted(self) -> tuple[GMM, torch.Tensor, int]:
        if self.gmm is None or self.q_a is None or self.n_inputs is None:
            raise RuntimeError("TangentGMM is not fitted: call fit() or from_gmm() first")
        return self.gmm, self.q_a, self.n_inputs

    # ------------------------------------------------------------------ construction
    def fit(self, inputs: ArrayLike, quaternions: ArrayLike, q_a: ArrayLike | None = None) -> TangentGMM:
        """Fit the GMM on ``[inputs, log_{q_a}(quaternions)]``.

        :param inputs: ``(N, Din)`` queries (e.g. positions in the goal frame), or ``(N,)``.
        :param quaternions: ``(N, 4)`` unit quaternions ``(w, x, y, z)``; their signs do not matter.
        :param q_a: ``(4,)`` auxiliary quaternion (goal / pre-assembly orientation); default: the chordal
            mean of ``quaternions`` (seed 000 eq. 9).
        """
        x = self._inputs(inputs, "inputs")
        q = as_float_tensor(quaternions, "quaternions", like=x)
        check_ndim(q, "quaternions", (2,), "(N, 4) with components (w, x, y, z)")
        if q.shape[0] != x.shape[0] or q.shape[1] != 4:
            raise ValueError(
                f"quaternions must have shape ({x.shape[0]}, 4) to match inputs {tuple(x.shape)}, "
                f"got {tuple(q.shape)}"
            )
        if q_a is None:
            qa = quat_mean(q)
        else:
            qa = as_float_tensor(q_a, "q_a", like=x)
            if qa.shape != (4,):
                raise ValueError(f"q_a must have shape (4,), got {tuple(qa.shape)}")
        eta = log_map(q, qa, form=self.form)
        self.gmm = GMM(n_components=self.n_components, **self._gmm_kwargs).fit(torch.cat((x, eta), dim=-1))
        self.q_a = qa
        self.n_inputs = x.shape[1]
        return self

    @classmethod
    def from_gmm(cls, gmm: GMM, q_a: ArrayLike, *, n_inputs: int, form: TangentForm = "frame") -> TangentGMM:
        """Wrap a GMM over ``[inputs (n_inputs), eta (3)]`` (e.g. built with ``GMM.from_params``)."""
        if gmm.batch_size is not None:
            raise ValueError("TangentGMM wraps an unbatched GMM")
        if gmm.n_features != n_inputs + 3:
            raise ValueError(
                f"the GMM has {gmm.n_features} dimensions; expected n_inputs + 3 = {n_inputs + 3}"
            )
        model = cls(gmm.n_components, form=form)
        qa = as_float_tensor(q_a, "q_a", like=gmm.means)
        if qa.shape != (4,):
            raise ValueError(f"q_a must have shape (4,), got {tuple(qa.shape)}")
        model.gmm, model.q_a, model.n_inputs = gmm, qa, int(n_inputs)
        return model

    # ------------------------------------------------------------------ regression
    def predict(
        self,
        x_in: ArrayLike,
        q_a: ArrayLike | None = None,
        covariance: CovarianceForm = "exact",
    ) -> TangentPrediction:
        r"""Orientation from the inputs by GMR in the tangent space, seed 000 eq. 7.

        :param x_in: ``(M, Din)`` queries (or ``(M,)`` when ``Din = 1``).
        :param q_a: auxiliary quaternion for the exp map back, ``(4,)`` or ``(M, 4)``; default: the one
            used for fitting. Passing a new goal orientation generalises in ``form="frame"``.
        :param covariance: ``"exact"`` mixture covariance or ``"sum_h2"`` (the paper's eq. 7).
        :return: :class:`TangentPrediction` (quaternion, tangent mean, tangent covariance);
            differentiable w.r.t. ``x_in``, the GMM parameters and ``q_a``.
        """
        gmm, qa_fit, d_in = self._require_fitted()
        x = self._inputs(x_in, "x_in", like=gmm.means)
        if x.shape[1] != d_in:
            raise ValueError(f"x_in must have shape (M, {d_in}), got {tuple(x.shape)}")
        in_dims: Sequence[int] = list(range(d_in))
        out_dims: Sequence[int] = list(range(d_in, d_in + 3))
        mean, cov = gmm.predict(x, in_dims=in_dims, out_dims=out_dims, covariance=covariance)
        qa = qa_fit if q_a is None else as_float_tensor(q_a, "q_a", like=mean)
        return TangentPrediction(exp_map(mean, qa, form=self.form), mean, cov)

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and configuration (loads with ``weights_only=True``)."""
        gmm, qa, d_in = self._require_fitted()
        return {
            "format": _FORMAT,
            "form": self.form,
            "n_inputs": d_in,
            "q_a": qa.detach().cpu(),
            "gmm": gmm.state_dict(),
        }

    def save(self, path: str | PathLike[str]) -> None:
        """Write with ``torch.save`` (tensors + plain config; loads with ``weights_only=True``)."""
        save_state(self.state_dict(), path)

    @classmethod
    def load(cls, path: str | PathLike[str], map_location: str | torch.device | None = None) -> TangentGMM:
        """Load a model written by :meth:`save` without arbitrary unpickling."""
        state = load_state(path, _FORMAT, map_location)
        gmm = GMM.from_state_dict(state["gmm"])
        return cls.from_gmm(gmm, state["q_a"], n_inputs=int(state["n_inputs"]), form=state["form"])

    def __repr__(self) -> str:
        fitted = "fitted" if self.gmm is not None else "not fitted"
        return f"TangentGMM(n_components={self.n_components}, form={self.form!r}, {fitted})"
