"""Load triton's LLVM before an OpenGL library loads Mesa's, so that headless rendering and
``torch._dynamo`` / ``torch.compile`` can share one process.

Why (measured on this machine, torch 2.14.1, triton 3.8.0, mujoco 3.3.7, Mesa with ``libLLVM-15``):
PyOpenGL loads ``libOSMesa`` with ``RTLD_GLOBAL`` (at ``import mujoco`` when ``MUJOCO_GL=osmesa``),
and Mesa's EGL loads its DRI driver with ``RTLD_GLOBAL`` (when the first EGL context is created).
Both link ``libLLVM-15``, which thereby enters the process's global symbol scope. triton's
``libtriton.so`` carries its own LLVM and exports its symbols (about 65 000), so loading it later
(``import torch._dynamo`` does, and so do torchvision and many other libraries) binds part of them
to Mesa's LLVM: ``Fatal Python error: Segmentation fault``. ``MUJOCO_GL=osmesa python -c "import
mujoco; import torch._dynamo"`` exits 139; with the imports swapped it works, and so does
``MUJOCO_GL=egl`` until a frame has been rendered.

The fix is the order: import triton (Python loads extension modules ``RTLD_NOW``, so every symbol of
``libtriton.so`` is bound to triton's own LLVM at load time) before any GL library. When an LLVM is
already mapped (the caller imported mujoco with ``MUJOCO_GL=osmesa`` before lfd_torch), triton is
loaded with ``RTLD_DEEPBIND`` instead, so that it still resolves its symbols in itself first.
"""

from __future__ import annotations

import importlib.util
import os
import sys

__all__ = ["load_triton_first", "gl_platform_selected"]

_DISABLED = ("", "disable", "disabled", "off", "false", "0")


def gl_platform_selected() -> bool:
    """True when ``MUJOCO_GL`` or ``PYOPENGL_PLATFORM`` names an OpenGL platform (``egl``,
    ``osmesa``, ``glx``, ``glfw``, ...), i.e. when mujoco or PyOpenGL may load a GL library."""
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    return gl not in _DISABLED or platform != ""


def _llvm_mapped() -> bool:
    """Whether some ``libLLVM`` shared object is already loaded into this process (Linux)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            return "libLLVM" in maps.read()
    except OSError:  # no procfs: assume the worst, DEEPBIND is harmless when nothing clashes
        return True


def load_triton_first() -> bool:
    """Import triton now, before an OpenGL library brings in Mesa's LLVM (idempotent).

    :returns: True when triton is loaded (now or before), False when it is not installed (nothing to
        protect then: without triton, ``torch._dynamo`` loads no LLVM).
    """
    if "triton" in sys.modules:
        return True
    if importlib.util.find_spec("triton") is None:
        return False
    flags = sys.getdlopenflags()
    if _llvm_mapped() and hasattr(os, "RTLD_DEEPBIND"):
        sys.setdlopenflags(flags | os.RTLD_DEEPBIND)
    try:
        import triton  # noqa: F401
    except ImportError:  # a broken triton: torch._dynamo will not load it either
        return False
    finally:
        sys.setdlopenflags(flags)
    return True
