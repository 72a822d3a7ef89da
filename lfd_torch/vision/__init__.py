"""Vision-guided approach of seed 002 (sec. III-A): base localisation from a calibrated camera image,
reach planning to a pose above the base and the switch to the contact phase.

* :mod:`lfd_torch.vision.localize` -- threshold + morphological closing, Canny, Hough circles
  (OpenCV), clutter rejection by the base's latches, pinhole back-projection
  (:class:`~lfd_torch.vision.localize.BaseLocalizer`), a noisy camera
  (:class:`~lfd_torch.vision.localize.CameraNoise`);
* :mod:`lfd_torch.vision.camera` -- the snap-fit's world-fixed ``table_cam`` rendered headless
  (:class:`~lfd_torch.vision.camera.TableCamera`);
* :mod:`lfd_torch.vision.approach` -- reach planning above the estimated base, the descent to the
  contact switch, and the full assembly (vision -> contact -> pose adjustment -> latched).
"""

from lfd_torch.vision.localize import (
    BaseLocalizer,
    CameraNoise,
    Localization,
    LocalizerConfig,
    pixel_to_plane,
    project_points,
)

__all__ = [
    "BaseLocalizer",
    "CameraNoise",
    "Localization",
    "LocalizerConfig",
    "pixel_to_plane",
    "project_points",
]
