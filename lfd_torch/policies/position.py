r"""Position policy: (alpha-)TP-GMR over task frames with the phase ``t in [0, 1]`` as query.

Seed 000 sec. 2.2.1, eq. 1-4. The data vector is ``xi = [t, x, y, z]``; demo ``m`` is seen from its
``J`` frames through ``xi^(j) = A_j^-1 (xi - b_j)`` with ``A_j = blockdiag(1, R_j)``, ``b_j = [0, p_j]``
(eq. 2). A TP-GMM (eq. 1) is fitted by EM with the joint-over-frames E-step, K fixed or selected by
the config's ``criterion`` over whole demonstrations as groups (BIC by default); the
trajectory for new frames is TP-GMR with per-step frame weights ``alpha_n^(j)`` (eq. 4, computed once
from the aligned demos, interpolated in ``t``) or ``alpha = 1`` (plain TP-GMR).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from lfd_torch.data import Pose
from lfd_torch.geometry import project_demos_to_frames, project_to_frames
from lfd_torch.mixtures import TPGMM, FrameWeights, frame_weights_from_demos
from lfd_torch.mixtures.selection import SelectionResult
from lfd_torch.policies.config import ModelSelectionConfig
from lfd_torch.policies.fitting import demo_groups, fit_mixture
from lfd_torch.policies.frames import pose_frames

__all__ = ["TrajectoryModel"]


class TrajectoryModel:
    """TP-GMM of ``[t, position]`` over ``J`` named frames, reproduced by (alpha-)TP-GMR.

    :param selection: K fixed or selected (``criterion``: BIC, AIC or held-out demonstrations).
    :param frame_names: names of the ``J`` frames (e.g. ``("initial", "pre_assembly")``).
    :param use_frame_weights: alpha-TP-GMR (seed 000 eq. 4) instead of alpha = 1.
    :param fusion: ``"outputs"`` (eq. 3: GMR per frame, then the product) or ``"components"``.
    :param frame_weight_norm: norm of eq. 4 (``"fro"`` or ``"spectral"``).

    After :meth:`fit`: ``tpgmm`` (:class:`~lfd_torch.mixtures.TPGMM`), ``selection`` (the BIC sweep or
    None), ``frame_weights`` (:class:`~lfd_torch.mixtures.FrameWeights` or None), ``X_frames``
    ``(J, M, N, 4)`` the aligned demos seen from each frame (for plots like seed 000 Fig. 8).
    """

    def __init__(
        self,
        selection: ModelSelectionConfig,
        frame_names: Sequence[str],
        use_frame_weights: bool = True,
        fusion: str = "outputs",
        frame_weight_norm: str = "fro",
    ) -> None:
        if fusion not in ("outputs", "components"):
            raise ValueError(f"fusion must be 'outputs' or 'components', got {fusion!r}")
        self.selection_config = selection
        self.frame_names = tuple(frame_names)
        self.use_frame_weights = bool(use_frame_weights)
        self.fusion = fusion
        self.frame_weight_norm = frame_weight_norm
        self.tpgmm: TPGMM | None = None
        self.selection: SelectionResult | None = None
        self.frame_weights: FrameWeights | None = None
        self.X_frames: Tensor | None = None

    def fit(self, t: Tensor, positions: Tensor, frames: Sequence[Sequence[Pose]]) -> TrajectoryModel:
        """Fit on aligned demos.

        :param t: ``(N,)`` phase grid.  :param positions: ``(M, N, 3)`` world positions.
        :param frames: ``M`` sequences of ``J`` poses (demo ``m``'s frames, in ``frame_names`` order).
        """
        m, n, _ = positions.shape
        if len(frames) != m or any(len(f) != len(self.frame_names) for f in frames):
            raise ValueError(
                f"need {m} demos x {len(self.frame_names)} frames {self.frame_names}, got "
                f"{[len(f) for f in frames]}"
            )
        x = torch.cat([t.to(positions).expand(m, n).unsqueeze(-1), positions], dim=-1)  # (M, N, 4)
        ab = [pose_frames(f) for f in frames]
        a = torch.stack([p[0] for p in ab])  # (M, J, 4, 4)
        b = torch.stack([p[1] for p in ab])  # (M, J, 4)
        data = project_demos_to_frames(x, a, b)  # (J, M*N, 4)
        sel = self.selection_config
        model, self.selection = fit_mixture(data, sel, demo_groups([n] * m, data.device))
        assert isinstance(model, TPGMM)
        self.tpgmm = model
        self.X_frames = project_to_frames(x, a, b).transpose(0, 1).contiguous()  # (J, M, N, 4)
        self.frame_weights = (
            frame_weights_from_demos(self.X_frames, dims=[1, 2, 3], phase=t, norm=self.frame_weight_norm)  # type: ignore[arg-type]
            if self.use_frame_weights and m > 1
            else None
        )
        return self

    def _model(self) -> TPGMM:
        if self.tpgmm is None:
            raise RuntimeError("TrajectoryModel is not fitted: call fit() first")
        return self.tpgmm

    @property
    def n_components(self) -> int:
        return self._model().n_components

    @property
    def time_centres(self) -> Tensor:
        """``(K,)`` the phase entries ``mu_t,k`` of the centres (identical in every frame)."""
        return self._model().means[0, :, 0]

    def generate(self, t: Tensor, frames: Sequence[Pose]) -> tuple[Tensor, Tensor]:
        """TP-GMR for new frames.

        :param t: ``(T,)`` query phases.  :param frames: ``J`` poses in ``frame_names`` order.
        :return: mean ``(T, 3)`` and covariance ``(T, 3, 3)`` of the world position.
        """
        tp = self._model()
        if len(frames) != len(self.frame_names):
            raise ValueError(f"need the {len(self.frame_names)} frames {self.frame_names}, got {len(frames)}")
        a, b = pose_frames(frames)
        t = t.to(torch.float64).reshape(-1)
        alpha = None if self.frame_weights is None else self.frame_weights.at(t)
        mean, cov = tp.predict(
            t.unsqueeze(-1),
            a,
            b,
            in_dims=[0],
            out_dims=[1, 2, 3],
            frame_weights=alpha,
            fusion=self.fusion,  # type: ignore[arg-type]
        )
        return mean, cov
