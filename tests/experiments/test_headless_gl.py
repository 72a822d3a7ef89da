"""Headless rendering and experiments under both GL backends, each in a fresh subprocess.

``MUJOCO_GL`` decides which OpenGL library mujoco loads at import, so every case runs in its own
interpreter. A backend that is missing on the machine FAILS these tests (``render_png`` must report
the backend that was asked for); it is not skipped: the README promises both.

The OSMesa cases are the regression tests of issue 9 item 5: PyOpenGL loads ``libOSMesa`` with
``RTLD_GLOBAL``, which puts Mesa's ``libLLVM`` in the global symbol scope, and a later load of
triton's ``libtriton.so`` (pulled in by ``torch._dynamo``) bound its LLVM symbols to it:
``Fatal Python error: Segmentation fault`` (exit 139).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BACKENDS = ["egl", "osmesa"]

_RENDER = r"""
import sys
from pathlib import Path
{first}
from lfd_torch.sim.render import render_png
from lfd_torch.sim.tasks import PegInHoleEnv

env = PegInHoleEnv()
env.reset(seed=0)
out = Path(sys.argv[1])
img = render_png(env.model, env.data, out, width=160, height=120, backend=sys.argv[2])
import lfd_torch.sim.render as r
assert r._BACKEND == sys.argv[2], (r._BACKEND, sys.argv[2])
assert img.shape == (120, 160, 3) and img.std() > 5, (img.shape, img.std())
assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
import torch._dynamo  # what torch.compile and many libraries import; loads triton's LLVM
import torch

y = torch.compile(lambda x: torch.sin(x) + 1.0)(torch.zeros(4))  # compiles and runs a kernel
assert torch.equal(y, torch.ones(4)), y
print("rendered", r._BACKEND, int(img.std()))
"""


def _env(backend: str) -> dict[str, str]:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env.pop("PYOPENGL_PLATFORM", None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["OMP_NUM_THREADS"] = "1"
    return env


@pytest.mark.parametrize("first", ["lfd_torch", "mujoco"], ids=["lfd_torch_first", "mujoco_first"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_render_png_then_dynamo_in_subprocess(backend: str, first: str, tmp_path: Path) -> None:
    """``render_png`` renders with the requested backend, and importing ``torch._dynamo`` afterwards
    does not crash, whichever of lfd_torch / mujoco the script imports first."""
    script = _RENDER.format(first=f"import {first}")
    out = tmp_path / "peg.png"
    proc = subprocess.run(
        [sys.executable, "-c", script, str(out), backend],
        env=_env(backend),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, f"rc {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    assert f"rendered {backend}" in proc.stdout


@pytest.mark.parametrize("backend", BACKENDS)
def test_quick_experiment_in_subprocess(backend: str, run_cli, tiny_replay, tmp_path: Path) -> None:
    """The quick experiment (tiny replay variant) runs to completion under ``MUJOCO_GL=<backend>``."""
    # PYOPENGL_PLATFORM too: an in-process EGL render earlier in the session (mujoco.egl) sets it to
    # "egl" in this process's environment, and mujoco.osmesa refuses to load under that
    gl = {"MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    proc = run_cli("experiment=two_phase_vs_tpgmm_quick", *tiny_replay, env=gl)
    assert proc.returncode == 0
    assert list((tmp_path / "out").rglob("results.json")), "no results.json written"
