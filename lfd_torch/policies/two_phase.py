r"""The two-phase LfD assembly policy of seed 000 (sec. 2): approaching + assembling, switch strategy.

Fitting (:meth:`TwoPhasePolicy.fit`):

1. phases from the demonstrator's labels or automatically (:mod:`lfd_torch.align.segmentation`);
2. per phase, DTW alignment to the medoid demo (approach compared in each demo's pre-assembly frame,
   assembly in its goal frame), resampling to ``n_approach`` / ``n_assembly`` points on ``t in [0, 1]``;
3. the pre-assembly frame as a constant transform of the goal frame (eq. 9, :class:`PreAssemblyFrame`);
4. approaching policy: alpha-TP-GMR over the initial and pre-assembly frames (eq. 1-4, frame weights
   from the demos); assembling policy: TP-GMR (alpha = 1) over the pre-assembly and goal frames;
   K of each fixed or selected by ``criterion`` (BIC by default, the paper's; ``"aic"``, or
   ``"heldout"``: leave-one-demonstration-out likelihood, :mod:`lfd_torch.mixtures.selection`);
5. orientation policies (eq. 5-7, tangent form ``"frame"``) queried by the position in the
   pre-assembly frame (approach) and the goal frame (assembly); a wrench policy (eq. 8) on the
   assembling phase queried by the position in the goal frame.

Planning (:meth:`TwoPhasePolicy.plan`) for frames ``{initial, goal}``:

* ``pre = PreAssemblyFrame.compose(goal)``; approach ``xi_app(t)`` from ``{initial, pre}``, its
  orientation ``q_app = exp-map GMR at xi_app`` in ``pre``;
* **switch strategy** (sec. 2.2.1): the approach's last pose ``(xi_app(1), q_app(1))`` is the *dummy
  pre-assembly frame* of the assembling policy, ``xi_ass(t)`` from ``{dummy, goal}``; the cutting
  points are the generated points at ``t_app* = max_k mu_t,k`` (approach's temporally last centre)
  and ``t_ass* = min_k mu_t,k`` (assembly's first); the approach after its cut and the assembly before
  its cut are removed and ``n~_ass`` points (the index of the assembling cut, so the assembly keeps its
  point count; ``bridge_points`` overrides) are interpolated linearly strictly between the two cuts;
* bridge orientation: re-queried at each bridge position from both orientation policies and blended by
  slerp with the bridge parameter ``s in (0, 1)`` (``s -> 0``: the approach policy in the pre-assembly
  frame, ``s -> 1``: the assembly policy in the goal frame), so orientation is continuous at both cuts;
* phase labels: approach part and bridge ``"approaching"`` (free-space motion, stiff gains), assembly
  part ``"assembling"`` (compliant gains, wrench feed-forward and band).

``Plan.extras``: ``goal_pose``, ``pre_assembly_pose``, ``dummy_pre_assembly_pose`` (:class:`Pose`),
``cut_approach`` / ``cut_assembly`` (indices into the raw trajectories), ``t_cut_approach`` /
``t_cut_assembly``, ``n_bridge``, ``bridge`` (``(start, stop)`` plan indices), ``approach_raw`` /
``assembly_raw`` (the uncut ``(N, 3)`` trajectories), ``wrench`` / ``wrench_cov`` (the wrench GMR along
the plan, ``(T, 6)`` / ``(T, 6, 6)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from lfd_torch.data import DemonstrationSet, Pose
from lfd_torch.geometry import quat_align, quat_make_continuous, quat_slerp
from lfd_torch.policies.base import EpisodeFrames, Plan
from lfd_torch.policies.config import TwoPhaseConfig, build_config
from lfd_torch.policies.fitting import selection_info
from lfd_torch.policies.frames import PreAssemblyFrame, episode_frames, to_f64_pose
from lfd_torch.policies.orientation import OrientationModel
from lfd_torch.policies.position import TrajectoryModel
from lfd_torch.policies.prep import align_segments, phase_segments, prepare_set
from lfd_torch.policies.tracking import TrackingPolicy
from lfd_torch.policies.wrench import WrenchModel

__all__ = ["SwitchResult", "switch_trajectories", "TwoPhasePolicy"]

PHASES = ("approaching", "assembling")


@dataclass
class SwitchResult:
    """Output of :func:`switch_trajectories`.

    :ivar positions: ``(T, 3)`` the joined trajectory.
    :ivar source: ``(T,)`` int64: 0 approach, 1 bridge, 2 assembly.
    :ivar cut_approach: index of the approach cutting point (kept, last approach point).
    :ivar cut_assembly: index of the assembly cutting point (kept, first assembly point).
    :ivar n_bridge: number of interpolated points.
    :ivar bridge_s: ``(n_bridge,)`` interpolation parameters in ``(0, 1)``.
    """

    positions: Tensor
    source: Tensor
    cut_approach: int
    cut_assembly: int
    n_bridge: int
    bridge_s: Tensor


def switch_trajectories(
    approach: Tensor,
    assembly: Tensor,
    t_approach: Tensor,
    t_assembly: Tensor,
    t_cut_approach: float,
    t_cut_assembly: float,
    n_bridge: int | None = None,
) -> SwitchResult:
    """Seed 000's switch strategy on two generated position trajectories (module docstring).

    :param approach: ``(Na, 3)``; :param assembly: ``(Nb, 3)``.
    :param t_approach: ``(Na,)`` and :param t_assembly: ``(Nb,)`` their phase grids.
    :param t_cut_approach: ``max_k mu_t,k`` of the approaching policy.
    :param t_cut_assembly: ``min_k mu_t,k`` of the assembling policy.
    :param n_bridge: interpolated points; None = ``n~_ass`` = the assembly cut's index.
    """
    ia = int((t_approach - t_cut_approach).abs().argmin())
    ib = int((t_assembly - t_cut_assembly).abs().argmin())
    nb = ib if n_bridge is None else int(n_bridge)
    if nb < 0:
        raise ValueError(f"n_bridge must be >= 0, got {nb}")
    s = torch.arange(1, nb + 1, dtype=approach.dtype) / (nb + 1)
    a, b = approach[ia], assembly[ib]
    bridge = a + s[:, None] * (b - a)
    pos = torch.cat([approach[: ia + 1], bridge, assembly[ib:]])
    src = torch.cat(
        [
            torch.zeros(ia + 1, dtype=torch.int64),
            torch.ones(nb, dtype=torch.int64),
            torch.full((assembly.shape[0] - ib,), 2, dtype=torch.int64),
        ]
    )
    return SwitchResult(pos, src, ia, ib, nb, s)


class TwoPhasePolicy(TrackingPolicy):
    """Seed 000's framework (module docstring). ``name = "two_phase"``.

    :param config: :class:`~lfd_torch.policies.config.TwoPhaseConfig`, a mapping, or None (defaults);
        keyword overrides are merged in.

    After :meth:`fit`: ``approach`` / ``assembly`` (:class:`TrajectoryModel`), ``orientation_approach``
    / ``orientation_assembly`` (:class:`OrientationModel`), ``wrench_model`` (:class:`WrenchModel`),
    ``pre_assembly`` (:class:`PreAssemblyFrame`), ``aligned`` (the per-phase aligned demos) and
    ``fit_info`` (chosen K per model, BIC curves).
    """

    name = "two_phase"

    def __init__(self, config: TwoPhaseConfig | Any = None, **overrides: Any) -> None:
        self.config = build_config(TwoPhaseConfig, config, **overrides)
        c = self.config
        if c.n_approach < 2 or c.n_assembly < 2:
            raise ValueError("n_approach and n_assembly must be >= 2")
        if c.pre_frame_training not in ("measured", "composed"):
            raise ValueError(
                f"pre_frame_training must be 'measured' or 'composed', got {c.pre_frame_training!r}"
            )
        self._init_execution(c)

    # ------------------------------------------------------------------ fitting
    def fit(self, demos: DemonstrationSet) -> TwoPhasePolicy:
        c = self.config
        ds = prepare_set(demos, c.segmentation)
        app_seg, ass_seg, switch_poses = phase_segments(ds)
        inits, goals = episode_frames(ds)
        self.pre_assembly = PreAssemblyFrame.fit(goals, switch_poses, c.pre_frame_method)
        pres = (
            switch_poses
            if c.pre_frame_training == "measured"
            else [self.pre_assembly.compose(g) for g in goals]
        )
        app = align_segments(app_seg, pres, c.n_approach, c.alignment)
        ass = align_segments(ass_seg, goals, c.n_assembly, c.alignment)
        self.aligned = {"approaching": app, "assembling": ass}
        self.approach = TrajectoryModel(
            c.approach, ("initial", "pre_assembly"), c.frame_weights, c.fusion, c.frame_weight_norm
        ).fit(app.t, app.positions, [[i, p] for i, p in zip(inits, pres, strict=True)])
        self.assembly = TrajectoryModel(c.assembly, ("pre_assembly", "goal"), False, c.fusion).fit(
            ass.t, ass.positions, [[p, g] for p, g in zip(pres, goals, strict=True)]
        )
        self.orientation_approach = OrientationModel(c.orientation).fit(app.positions, app.quaternions, pres)
        self.orientation_assembly = OrientationModel(c.orientation).fit(ass.positions, ass.quaternions, goals)
        self.wrench_model = WrenchModel(c.wrench).fit(ass.positions, ass.wrench, goals)
        self.fit_info = {
            "k_approach": self.approach.n_components,
            "k_assembly": self.assembly.n_components,
            "k_orientation_approach": self.orientation_approach.n_components,
            "k_orientation_assembly": self.orientation_assembly.n_components,
            "k_wrench": self.wrench_model.n_components,
            "phase_source": c.segmentation.source,
            "n_demos": len(ds),
        }
        for key, model in (("approach", self.approach), ("assembly", self.assembly)):
            self.fit_info.update(selection_info(key, model.selection))
        return self

    def _fitted(self) -> None:
        if not hasattr(self, "approach"):
            raise RuntimeError("TwoPhasePolicy is not fitted: call fit(demos) first")

    # ------------------------------------------------------------------ planning
    def plan(self, frames: EpisodeFrames) -> Plan:
        self._fitted()
        c = self.config
        init, goal = to_f64_pose(frames.initial), to_f64_pose(frames.goal)
        pre = self.pre_assembly.compose(goal)
        t_app = torch.linspace(0.0, 1.0, c.n_approach, dtype=torch.float64)
        t_ass = torch.linspace(0.0, 1.0, c.n_assembly, dtype=torch.float64)
        p_app, _ = self.approach.generate(t_app, [init, pre])
        q_app, _ = self.orientation_approach.query(p_app, pre)
        dummy = Pose(p_app[-1].clone(), q_app[-1].clone())
        p_ass, _ = self.assembly.generate(t_ass, [dummy, goal])
        q_ass, _ = self.orientation_assembly.query(p_ass, goal)
        sw = switch_trajectories(
            p_app,
            p_ass,
            t_app,
            t_ass,
            float(self.approach.time_centres.max()),
            float(self.assembly.time_centres.min()),
            c.bridge_points,
        )
        bridge = sw.positions[sw.source == 1]
        q_parts = [q_app[: sw.cut_approach + 1]]
        if sw.n_bridge:
            qa, _ = self.orientation_approach.query(bridge, pre)
            qb, _ = self.orientation_assembly.query(bridge, goal)
            q_parts.append(quat_slerp(qa, qb, sw.bridge_s))
        q_parts.append(q_ass[sw.cut_assembly :])
        quats = quat_make_continuous(torch.cat(q_parts))  # sign continuity along the plan
        phase = (sw.source == 2).to(torch.int64)
        assert self.wrench_model is not None
        w, w_cov = self.wrench_model.predict(sw.positions, goal, c.band.covariance)
        start = sw.cut_approach + 1
        extras: dict[str, Any] = {
            "goal_pose": goal,
            "initial_pose": init,
            "pre_assembly_pose": pre,
            "dummy_pre_assembly_pose": dummy,
            "cut_approach": sw.cut_approach,
            "cut_assembly": sw.cut_assembly,
            "t_cut_approach": float(t_app[sw.cut_approach]),
            "t_cut_assembly": float(t_ass[sw.cut_assembly]),
            "n_bridge": sw.n_bridge,
            "bridge": (start, start + sw.n_bridge),
            "bridge_s": sw.bridge_s,
            "source": sw.source,
            "approach_raw": p_app,
            "assembly_raw": p_ass,
            "wrench": w,
            "wrench_cov": w_cov,
        }
        return Plan(sw.positions, quats, phase, PHASES, extras)

    # ------------------------------------------------------------------ execution hooks
    def _k_pos(self, phase_name: str) -> float:
        c = self.config
        return c.k_pos_assembling if phase_name == "assembling" else c.k_pos_approaching

    def _online_orientation(self, plan: Plan, index: int, position: Tensor) -> Tensor:
        """Eq. 7 at the measured position: approach policy in the pre-assembly frame, assembly policy in
        the goal frame, the slerp blend of both on the bridge."""
        ex = plan.extras
        p = position.reshape(1, 3)
        src = int(ex["source"][index])
        if src == 0:
            q, _ = self.orientation_approach.query(p, ex["pre_assembly_pose"])
        elif src == 2:
            q, _ = self.orientation_assembly.query(p, ex["goal_pose"])
        else:
            s = ex["bridge_s"][index - ex["bridge"][0]].reshape(1)
            qa, _ = self.orientation_approach.query(p, ex["pre_assembly_pose"])
            qb, _ = self.orientation_assembly.query(p, ex["goal_pose"])
            q = quat_slerp(qa, qb, s)
        return quat_align(q[0], plan.quaternions[index].to(torch.float64))
