"""Gaussian mixtures in torch: GMM / EM / BIC, GMR, TP-GMM / TP-GMR with frame weights, tangent-space
(S^3) mixtures for orientation, corrections."""

from lfd_torch.mixtures.correction import add_correction, add_tp_correction
from lfd_torch.mixtures.frame_weights import FrameWeights, frame_weights_from_demos
from lfd_torch.mixtures.gaussian import product_of_gaussians
from lfd_torch.mixtures.gmm import GMM
from lfd_torch.mixtures.gmr import condition_mixture
from lfd_torch.mixtures.selection import SelectionResult, select_gmm, select_tpgmm
from lfd_torch.mixtures.tangent import TangentGMM, TangentPrediction
from lfd_torch.mixtures.tpgmm import TPGMM

__all__ = [
    "GMM",
    "TPGMM",
    "FrameWeights",
    "SelectionResult",
    "TangentGMM",
    "TangentPrediction",
    "add_correction",
    "add_tp_correction",
    "condition_mixture",
    "frame_weights_from_demos",
    "product_of_gaussians",
    "select_gmm",
    "select_tpgmm",
]
