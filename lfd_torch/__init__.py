"""lfd_torch: differentiable probabilistic learning from demonstration for robot assembly, in PyTorch.

Top-level names are the core models; subpackages: ``geometry`` (quaternions, task frames), ``mixtures``
(GMM / TP-GMM / GMR), ``align`` (DTW, resampling, phase), ``data`` (demonstrations, LeRobot datasets),
``sim`` (MuJoCo robots and assembly tasks).

With ``MUJOCO_GL`` (or ``PYOPENGL_PLATFORM``) set, importing the package first imports triton (when
installed), before mujoco can load Mesa's LLVM: otherwise ``MUJOCO_GL=osmesa`` followed by anything
that imports ``torch._dynamo`` segfaults (:mod:`lfd_torch._gl` says why).
"""

from lfd_torch._gl import gl_platform_selected, load_triton_first

if gl_platform_selected():  # before anything imports mujoco: see lfd_torch/_gl.py
    load_triton_first()

from lfd_torch.mixtures import GMM, TPGMM  # noqa: E402

__version__ = "0.1.0"
__all__ = ["GMM", "TPGMM", "__version__"]
