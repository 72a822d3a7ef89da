r"""Orientation policy: GMR in the tangent space of a frame's orientation, queried by position (eq. 5-7).

Seed 000 sec. 2.2.2. Each demo's orientation ``q`` and position ``p`` are expressed in *its own*
reference frame ``(o_m, q_m)`` (the pre-assembly frame for the approach, the goal frame for the
assembly): ``x = R_m^T (p - o_m)`` and ``eta = log(conj(q_m) * q)``. A GMM on ``phi = [x, eta]``
(K fixed or by BIC) gives, by GMR, ``eta_hat(x)``; for a (new) frame ``(o, q_f)`` the orientation at a
world position ``p`` is ``q_hat = q_f * exp(eta_hat(R^T (p - o)))``.

**Tangent form used: ``"frame"``** (:mod:`lfd_torch.geometry.quaternion`): ``eta`` lives on the
frame's axes, so a rotated goal rotates the whole orientation profile with it (the paper's world form
``log(q * conj(q_a))`` keeps world-axes offsets, right only for a fixed goal orientation). The two agree
when the frame orientation at reproduction equals the demonstrated one. The same query works on the
*measured* position online (eq. 7), which is what makes the coupling robust to tracking error.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from lfd_torch.data import Pose
from lfd_torch.geometry import log_map, quat_conj, quat_mul
from lfd_torch.mixtures import GMM
from lfd_torch.mixtures.tangent import TangentGMM
from lfd_torch.policies.config import ModelSelectionConfig
from lfd_torch.policies.fitting import demo_groups, fit_mixture
from lfd_torch.policies.frames import to_f64_pose

__all__ = ["OrientationModel"]

_IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)


class OrientationModel:
    """Tangent-space GMR of orientation given the position in a reference frame (module docstring).

    After :meth:`fit`: ``tangent`` (:class:`~lfd_torch.mixtures.tangent.TangentGMM`, ``form="frame"``
    with ``q_a`` = identity on frame-relative data) and ``inputs`` / ``eta`` (the training data).
    """

    form = "frame"

    def __init__(self, selection: ModelSelectionConfig) -> None:
        self.selection_config = selection
        self.tangent: TangentGMM | None = None

    def fit(self, positions: Tensor, quaternions: Tensor, frames: Sequence[Pose]) -> OrientationModel:
        """:param positions: ``(M, N, 3)``; :param quaternions: ``(M, N, 4)``; :param frames: ``M`` poses."""
        m = positions.shape[0]
        if len(frames) != m or quaternions.shape[:2] != positions.shape[:2]:
            raise ValueError("need one frame per demo and matching position / quaternion shapes")
        xs, qs = [], []
        for i, f in enumerate(frames):
            f = to_f64_pose(f)
            xs.append(f.to_local(positions[i]))
            qs.append(quat_mul(quat_conj(f.quaternion), quaternions[i]))
        x = torch.cat(xs)
        q = torch.cat(qs)
        q = q / q.norm(dim=-1, keepdim=True)
        eta = log_map(q, _IDENTITY, form="frame")
        sel = self.selection_config
        data = torch.cat([x, eta], dim=-1)
        gmm, _ = fit_mixture(data, sel, demo_groups([int(p.shape[0]) for p in xs], data.device))
        assert isinstance(gmm, GMM)
        self.tangent = TangentGMM.from_gmm(gmm, _IDENTITY, n_inputs=3, form="frame")
        self.inputs, self.eta = x, eta
        return self

    def _model(self) -> TangentGMM:
        if self.tangent is None:
            raise RuntimeError("OrientationModel is not fitted: call fit() first")
        return self.tangent

    @property
    def n_components(self) -> int:
        return self._model().n_components

    def query(self, positions: Tensor, frame: Pose) -> tuple[Tensor, Tensor]:
        """Orientation at world ``positions (T, 3)`` for the reference ``frame`` (eq. 7).

        :return: quaternions ``(T, 4)`` (w, x, y, z) and the tangent covariance ``(T, 3, 3)``
            (half-angle units, frame axes).
        """
        f = to_f64_pose(frame)
        x = f.to_local(positions.to(torch.float64).reshape(-1, 3))
        pred = self._model().predict(x, q_a=f.quaternion)
        return pred.quaternion, pred.covariance
