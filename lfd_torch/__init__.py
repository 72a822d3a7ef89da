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

import importlib.util as _importlib_util
import sys as _sys
from pathlib import Path as _Path


def _map_source_tree_configs() -> None:
    """Make ``lfd_torch.conf`` (Hydra's ``pkg://lfd_torch.conf``) the repository's top-level ``conf/``
    when running from a source checkout. An installed package has the configs at ``lfd_torch/conf``
    (setuptools maps the package ``lfd_torch.conf`` to ``conf/``, see pyproject.toml) and needs nothing."""
    here = _Path(__file__).resolve().parent
    conf = here.parent / "conf"
    if (here / "conf" / "__init__.py").is_file() or "lfd_torch.conf" in _sys.modules:
        return
    if not (conf / "__init__.py").is_file():
        return
    spec = _importlib_util.spec_from_file_location(
        "lfd_torch.conf", conf / "__init__.py", submodule_search_locations=[str(conf)]
    )
    assert spec is not None and spec.loader is not None
    module = _importlib_util.module_from_spec(spec)
    _sys.modules["lfd_torch.conf"] = module
    spec.loader.exec_module(module)
    globals()["conf"] = module  # as the import system sets a submodule on its package


_map_source_tree_configs()

from lfd_torch.mixtures import GMM, TPGMM  # noqa: E402

__version__ = "0.1.0"
__all__ = ["GMM", "TPGMM", "__version__"]
