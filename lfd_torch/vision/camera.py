"""The snap-fit's world-fixed camera as an image source for :mod:`lfd_torch.vision.localize`.

:class:`TableCamera` renders ``table_cam`` of a :class:`~lfd_torch.sim.tasks.SnapFitEnv` headless
(:class:`lfd_torch.sim.render.OffscreenRenderer`: EGL or OSMesa) with the robot and the held cover
hidden: the image the paper takes before the approach, with the camera not occluded (seed 002 sec.
IV-D: "the initial state assumed that the camera was not occluded"). Hiding moves those geoms to
render group 3 (off in MuJoCo's default visual options) for the one frame and back; geom groups do
not take part in the physics.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lfd_torch.vision.localize import BaseLocalizer, CameraNoise, LocalizerConfig

__all__ = ["TableCamera"]


class TableCamera:
    """Renders the snap-fit's ``table_cam`` (module docstring).

    :param env: a :class:`~lfd_torch.sim.tasks.SnapFitEnv` (unwrapped).
    :param width / height: image size [px] (the model's offscreen buffer is 640 x 480).
    :param backend: ``"egl"`` / ``"osmesa"`` / None (:func:`lfd_torch.sim.render.select_backend`).
    :param noise: a :class:`CameraNoise` applied to every image (None: a clean camera).
    :param seed: seed of the noise generator.
    """

    camera = "table_cam"

    def __init__(
        self,
        env: Any,
        width: int = 640,
        height: int = 480,
        backend: str | None = None,
        noise: CameraNoise | None = None,
        seed: int = 0,
    ) -> None:
        from lfd_torch.sim.render import OffscreenRenderer

        self.env = env
        self.width, self.height = int(width), int(height)
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._renderer = OffscreenRenderer(env.model, self.width, self.height, backend=backend)
        drv = env.driver
        self._hidden = np.concatenate([np.asarray(drv.robot_geoms), np.asarray(drv.part_geoms)]).astype(int)

    def parameters(self) -> dict[str, np.ndarray]:
        """``K`` (3, 3) and ``T_world_cam`` (4, 4) of the camera (the env's calibration)."""
        return self.env.camera_parameters(self.width, self.height, camera=self.camera)

    def localizer(self, config: LocalizerConfig | None = None) -> BaseLocalizer:
        """A :class:`BaseLocalizer` with this camera's calibration and the env's table / base heights."""
        p = self.parameters()
        return BaseLocalizer(
            p["K"], p["T_world_cam"], table_z=0.0, base_z=float(self.env._fixture_pos0[2]), config=config
        )

    def image(self) -> np.ndarray:
        """The current scene from ``table_cam`` without the robot (H, W, 3) uint8 RGB (noisy if set)."""
        m = self.env.model
        old = m.geom_group[self._hidden].copy()
        m.geom_group[self._hidden] = 3
        try:
            img = self._renderer.render(self.env.data, self.camera)
        finally:
            m.geom_group[self._hidden] = old
        if self.noise is not None:
            img = self.noise.apply(img, self._rng)
        return img

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()

    def __enter__(self) -> TableCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
