"""Policies: the LfD policy interface (``base``; each policy is a :class:`lfd_torch.eval.method.Method`),
the adapters from impedance commands to env actions (``adapters``), and the LfD policies built on them.

* :class:`TwoPhasePolicy` -- seed 000's two-phase framework (``two_phase``);
* :class:`SingleTPGMMPolicy` -- the single alpha-TP-GMR baselines (``tpgmm_k8``, ``tpgmm_k13``,
  ``tpgmm_bic``);
* :func:`make_policy` / :data:`POLICY_CONFIGS` -- the registry the experiments use;
* building blocks: :class:`TrajectoryModel` (position, eq. 1-4), :class:`OrientationModel` (eq. 5-7),
  :class:`WrenchModel` and :func:`wrench_band` (eq. 8), :class:`PreAssemblyFrame` (eq. 9),
  :func:`switch_trajectories` (sec. 2.2.1), :class:`PointTracker` (sec. 3.2).
"""

from lfd_torch.impedance import seed000_gains
from lfd_torch.policies.adapters import (
    K_APPROACH,
    K_ASSEMBLE,
    POSE_ACTION,
    command_to_action,
    impedance_observation,
)
from lfd_torch.policies.base import Command, EpisodeFrames, ImpedanceObservation, Plan, Policy
from lfd_torch.policies.config import (
    AlignmentConfig,
    ModelSelectionConfig,
    PolicyCommonConfig,
    SegmentationConfig,
    TPGMMBaselineConfig,
    TPGMMBICConfig,
    TPGMMK8Config,
    TPGMMK13Config,
    TrackingConfig,
    TwoPhaseConfig,
    WrenchBandConfig,
    build_config,
)
from lfd_torch.policies.frames import PreAssemblyFrame
from lfd_torch.policies.orientation import OrientationModel
from lfd_torch.policies.position import TrajectoryModel
from lfd_torch.policies.registry import METHOD_NAMES, POLICY_CONFIGS, default_config, make_policy
from lfd_torch.policies.tpgmm_baseline import SingleTPGMMPolicy
from lfd_torch.policies.tracking import PointTracker, TrackingPolicy
from lfd_torch.policies.two_phase import SwitchResult, TwoPhasePolicy, switch_trajectories
from lfd_torch.policies.wrench import BandCheck, WrenchModel, wrench_band

__all__ = [
    "METHOD_NAMES",
    "POLICY_CONFIGS",
    "AlignmentConfig",
    "BandCheck",
    "Command",
    "EpisodeFrames",
    "ModelSelectionConfig",
    "ImpedanceObservation",
    "K_APPROACH",
    "K_ASSEMBLE",
    "POSE_ACTION",
    "command_to_action",
    "impedance_observation",
    "OrientationModel",
    "Plan",
    "PointTracker",
    "Policy",
    "PreAssemblyFrame",
    "SegmentationConfig",
    "SingleTPGMMPolicy",
    "SwitchResult",
    "TPGMMBICConfig",
    "TPGMMBaselineConfig",
    "TPGMMK13Config",
    "TPGMMK8Config",
    "TrackingConfig",
    "TrackingPolicy",
    "TrajectoryModel",
    "PolicyCommonConfig",
    "TwoPhaseConfig",
    "TwoPhasePolicy",
    "WrenchBandConfig",
    "WrenchModel",
    "build_config",
    "default_config",
    "make_policy",
    "seed000_gains",
    "switch_trajectories",
    "wrench_band",
]
