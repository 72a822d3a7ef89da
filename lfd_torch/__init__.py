"""lfd_torch: differentiable probabilistic learning from demonstration for robot assembly, in PyTorch.

Top-level names are the core models; subpackages: ``geometry`` (quaternions, task frames), ``mixtures``
(GMM / TP-GMM / GMR), ``align`` (DTW, resampling, phase), ``data`` (demonstrations, LeRobot datasets),
``sim`` (MuJoCo robots and assembly tasks).
"""

from lfd_torch.mixtures import GMM, TPGMM

__version__ = "0.1.0"
__all__ = ["GMM", "TPGMM", "__version__"]
