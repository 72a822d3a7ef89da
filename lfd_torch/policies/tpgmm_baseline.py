r"""Single alpha-TP-GMR policy over the whole task: seed 000's baselines (sec. 3.3, Tables 1-2).

One TP-GMM of ``[t, x, y, z]`` over the initial and goal frames for the whole demonstration (no phase
separation, no pre-assembly pose), K = 8, K = 13 or K by BIC, reproduced by alpha-TP-GMR (frame weights
from the demos, eq. 4). For fairness the orientation and wrench policies are the proposed ones
(eq. 5-8) queried by the position in the goal frame: the orientation GMM fitted on the whole task, the
wrench GMM by default the proposed one (fitted on the assembling phase, ``wrench_data``); the wrench
band (and feed-forward) are active from the first contact (``band.start = "contact"``); one stiffness
throughout (``k_pos``, default the compliant 3000 N/m, see
:class:`~lfd_torch.policies.config.TPGMMBaselineConfig`).

The whole demonstrations are DTW-aligned to their medoid (compared in each demo's goal frame) and
resampled to ``n_points``. ``Plan.phase_names = ("task",)``; ``Plan.extras``: ``goal_pose``,
``initial_pose``, ``wrench`` / ``wrench_cov`` along the plan.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from lfd_torch.data import DemonstrationSet
from lfd_torch.geometry import quat_align, quat_make_continuous
from lfd_torch.policies.base import EpisodeFrames, Plan
from lfd_torch.policies.config import ModelSelectionConfig, TPGMMBaselineConfig, build_config
from lfd_torch.policies.fitting import selection_info
from lfd_torch.policies.frames import episode_frames, to_f64_pose
from lfd_torch.policies.orientation import OrientationModel
from lfd_torch.policies.position import TrajectoryModel
from lfd_torch.policies.prep import align_segments, phase_segments, prepare_set, whole_segments
from lfd_torch.policies.tracking import TrackingPolicy
from lfd_torch.policies.wrench import WrenchModel

__all__ = ["SingleTPGMMPolicy"]


class SingleTPGMMPolicy(TrackingPolicy):
    """One alpha-TP-GMR policy over the initial and goal frames (module docstring).

    :param config: :class:`~lfd_torch.policies.config.TPGMMBaselineConfig` (or a subclass such as
        ``TPGMMK8Config``), a mapping, or None; keyword overrides are merged in.
    :param name: the method name written into results (``tpgmm_k8``, ``tpgmm_k13``, ``tpgmm_bic``).
    """

    name = "tpgmm"

    def __init__(
        self, config: TPGMMBaselineConfig | Any = None, name: str | None = None, **overrides: Any
    ) -> None:
        cls = type(config) if isinstance(config, TPGMMBaselineConfig) else TPGMMBaselineConfig
        self.config = build_config(cls, config, **overrides)
        c = self.config
        if c.n_points < 2:
            raise ValueError("n_points must be >= 2")
        if name is not None:
            self.name = name
        else:
            self.name = "tpgmm_bic" if c.k is None else f"tpgmm_k{c.k}"
        self._init_execution(c)

    def fit(self, demos: DemonstrationSet) -> SingleTPGMMPolicy:
        c = self.config
        if len(demos) == 0:
            raise ValueError("no demonstrations to fit on")
        inits, goals = episode_frames(demos)
        whole = align_segments(whole_segments(demos), goals, c.n_points, c.alignment)
        self.aligned = {"task": whole}
        sel = ModelSelectionConfig(
            k=c.k,
            ks=list(c.ks),
            criterion=c.criterion,
            n_init=c.n_init,
            reg_covar=c.reg_covar,
            max_iter=c.max_iter,
            seed=c.seed,
        )
        self.model = TrajectoryModel(
            sel, ("initial", "goal"), c.frame_weights, c.fusion, c.frame_weight_norm
        ).fit(whole.t, whole.positions, [[i, g] for i, g in zip(inits, goals, strict=True)])
        self.orientation = OrientationModel(c.orientation).fit(whole.positions, whole.quaternions, goals)
        if c.wrench_data == "assembling":
            _, ass_seg, _ = phase_segments(prepare_set(demos, c.segmentation))
            ass = align_segments(ass_seg, goals, max(2, c.n_points // 2), c.alignment)
            self.wrench_model = WrenchModel(c.wrench).fit(ass.positions, ass.wrench, goals)
        elif c.wrench_data == "whole":
            self.wrench_model = WrenchModel(c.wrench).fit(whole.positions, whole.wrench, goals)
        else:
            raise ValueError(f"wrench_data must be 'assembling' or 'whole', got {c.wrench_data!r}")
        self.fit_info = {
            "k": self.model.n_components,
            "k_orientation": self.orientation.n_components,
            "k_wrench": self.wrench_model.n_components,
            "n_demos": len(demos),
        }
        self.fit_info.update(selection_info("", self.model.selection))
        return self

    def plan(self, frames: EpisodeFrames) -> Plan:
        if not hasattr(self, "model"):
            raise RuntimeError(f"{type(self).__name__} is not fitted: call fit(demos) first")
        c = self.config
        init, goal = to_f64_pose(frames.initial), to_f64_pose(frames.goal)
        t = torch.linspace(0.0, 1.0, c.n_points, dtype=torch.float64)
        pos, _ = self.model.generate(t, [init, goal])
        quats, _ = self.orientation.query(pos, goal)
        quats = quat_make_continuous(quats)  # sign continuity along the plan
        assert self.wrench_model is not None
        w, w_cov = self.wrench_model.predict(pos, goal, c.band.covariance)
        extras: dict[str, Any] = {"goal_pose": goal, "initial_pose": init, "wrench": w, "wrench_cov": w_cov}
        return Plan(pos, quats, torch.zeros(c.n_points, dtype=torch.int64), ("task",), extras)

    def _k_pos(self, phase_name: str) -> float:
        return self.config.k_pos

    def _online_orientation(self, plan: Plan, index: int, position: Tensor) -> Tensor:
        q, _ = self.orientation.query(position.reshape(1, 3), plan.extras["goal_pose"])
        return quat_align(q[0], plan.quaternions[index].to(torch.float64))
