"""Headless offscreen rendering of MuJoCo scenes to PNG (and optionally a rollout to an animated GIF).

Backends: EGL (``MUJOCO_GL=egl``; on this machine Mesa's ``libEGL_mesa`` renders on the CPU with
llvmpipe, on a GPU machine the vendor EGL is used) and OSMesa (``MUJOCO_GL=osmesa``, Debian package
``libosmesa6``, installed by ``scripts/setup.sh`` when run as root). PyOpenGL fixes its platform at the
first OpenGL import, so one process uses one backend: :func:`select_backend` honours ``MUJOCO_GL``
when it names ``egl`` / ``osmesa`` and otherwise tries EGL, then OSMesa, the first that creates a
context wins. Setting ``MUJOCO_GL`` before ``import mujoco`` is the most reliable; when mujoco was
imported without it (GLFW default, which needs a display), this module swaps in the headless context
class before creating the renderer.

Both backends load Mesa's ``libLLVM`` into the global symbol scope (OSMesa at ``import mujoco``, EGL at
the first context), which crashed a later ``import torch._dynamo`` (triton's own LLVM); ``import
lfd_torch`` with ``MUJOCO_GL`` set, and :func:`select_backend` in any case, import triton first
(:mod:`lfd_torch._gl`), so rendering and ``torch.compile`` work in one process under either backend.

PNG and GIF files are written with Pillow (a dependency of matplotlib).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np

from lfd_torch._gl import load_triton_first

__all__ = [
    "select_backend",
    "OffscreenRenderer",
    "render_png",
    "write_png",
    "render_rollout",
    "default_camera",
]

_BACKEND: str | None = None


def _context_class(name: str) -> type:
    load_triton_first()  # before the GL library brings Mesa's LLVM in (lfd_torch/_gl.py)
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise ValueError(f"unknown GL backend {name!r} (use 'egl' or 'osmesa')")
    return GLContext


def select_backend(preferred: str | None = None) -> str:
    """Pick and install a headless GL context class for ``mujoco.Renderer``; returns its name.

    :param preferred: ``"egl"`` or ``"osmesa"``; default ``MUJOCO_GL`` if it is one of those, else
        EGL then OSMesa.
    :raises RuntimeError: when no headless backend can create a context (the message lists why and
        which Debian packages provide them: ``libegl1 libegl-mesa0`` or ``libosmesa6``).
    """
    global _BACKEND
    if _BACKEND is not None and preferred in (None, _BACKEND):
        return _BACKEND
    env = os.environ.get("MUJOCO_GL", "").lower().strip()
    order = [preferred] if preferred else ([env] if env in ("egl", "osmesa") else ["egl", "osmesa"])
    errors: list[str] = []
    from mujoco import gl_context

    for name in order:
        assert name is not None
        try:
            cls = _context_class(name)
            ctx = cls(8, 8)
            ctx.make_current()
            ctx.free()
        except Exception as err:  # any failure to load or initialise this backend: try the next
            errors.append(f"{name}: {type(err).__name__}: {err}")
            continue
        gl_context.GLContext = cls  # what mujoco.Renderer instantiates
        _BACKEND = name
        return name
    raise RuntimeError(
        "no headless OpenGL backend works here ("
        + "; ".join(errors)
        + "). Install libegl1 + libegl-mesa0 (EGL) or libosmesa6 (OSMesa) and set MUJOCO_GL=egl|osmesa "
        "before importing mujoco."
    )


def default_camera(
    lookat: Sequence[float] = (0.45, 0.0, 0.3),
    distance: float = 1.5,
    azimuth: float = 140.0,
    elevation: float = -25.0,
) -> mujoco.MjvCamera:
    """A free camera looking at the Panda's workspace (lookat [m], distance [m], angles [deg])."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = distance
    cam.azimuth = azimuth
    cam.elevation = elevation
    return cam


class OffscreenRenderer:
    """Context-managed ``mujoco.Renderer`` on a headless backend (closes its GL context explicitly).

    :param model: the model; its ``<visual><global offwidth/offheight>`` must be >= width / height
        (:func:`lfd_torch.sim.robot.build_scene_xml` sets ``offscreen_size``).
    :param width: image width [px]. :param height: image height [px].
    :param backend: ``"egl"`` / ``"osmesa"`` / None (see :func:`select_backend`).
    """

    def __init__(
        self, model: mujoco.MjModel, width: int = 640, height: int = 480, backend: str | None = None
    ) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"width and height must be positive, got {width} x {height}")
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"{width} x {height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth} x {model.vis.global_.offheight}: raise <visual><global "
                "offwidth/offheight> (build_scene_xml(offscreen_size=...))"
            )
        self.backend = select_backend(backend)
        self._r: mujoco.Renderer | None = mujoco.Renderer(model, height=height, width=width)

    def render(
        self,
        data: mujoco.MjData,
        camera: str | int | mujoco.MjvCamera | None = None,
        scene_option: mujoco.MjvOption | None = None,
    ) -> np.ndarray:
        """RGB image (height, width, 3) uint8 of ``data`` (after ``mj_forward``).

        :param camera: a model camera name / id, an ``MjvCamera``, or None for :func:`default_camera`.
        """
        if self._r is None:
            raise RuntimeError("renderer is closed")
        cam = default_camera() if camera is None else camera
        if scene_option is None:
            self._r.update_scene(data, camera=cam)
        else:
            self._r.update_scene(data, camera=cam, scene_option=scene_option)
        return self._r.render().copy()

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._r is not None:
            self._r.close()
            self._r = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown: GL may already be gone
            self.close()


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB (H, W, 3) or RGBA (H, W, 4) uint8 image as PNG (with Pillow)."""
    from PIL import Image

    img = np.ascontiguousarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"image must be uint8 (H, W, 3|4), got {img.dtype} {img.shape}")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(out, format="PNG")
    return out


def render_png(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    path: str | Path,
    *,
    camera: str | int | mujoco.MjvCamera | None = None,
    width: int = 640,
    height: int = 480,
    backend: str | None = None,
) -> np.ndarray:
    """Render one frame of ``data`` and save it as PNG at ``path``; returns the (H, W, 3) image."""
    mujoco.mj_forward(model, data)
    with OffscreenRenderer(model, width, height, backend) as r:
        img = r.render(data, camera)
    write_png(path, img)
    return img


def render_rollout(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    advance: Callable[[mujoco.MjData], None],
    n_frames: int,
    path: str | Path,
    *,
    fps: int = 25,
    camera: str | int | mujoco.MjvCamera | None = None,
    width: int = 480,
    height: int = 360,
) -> list[np.ndarray]:
    """Render ``n_frames`` frames, calling ``advance(data)`` (e.g. 40 controlled physics steps) between
    them, and save an animated GIF (needs Pillow) or, for a path without ``.gif``, numbered PNGs
    ``<path>_0000.png ...``. Returns the frames."""
    if n_frames < 1:
        raise ValueError("n_frames must be >= 1")
    frames: list[np.ndarray] = []
    with OffscreenRenderer(model, width, height) as r:
        for _ in range(n_frames):
            mujoco.mj_forward(model, data)
            frames.append(r.render(data, camera))
            advance(data)
    p = Path(path)
    if p.suffix.lower() == ".gif":
        try:
            from PIL import Image
        except ImportError as err:  # pragma: no cover - Pillow comes with matplotlib
            raise ImportError(
                "GIF output needs Pillow (pip install pillow); or pass a path without .gif"
            ) from err
        p.parent.mkdir(parents=True, exist_ok=True)
        imgs = [Image.fromarray(f) for f in frames]
        imgs[0].save(p, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
    else:
        for i, f in enumerate(frames):
            write_png(p.with_name(f"{p.stem}_{i:04d}.png"), f)
    return frames
