"""Base localisation from one camera image (seed 002 sec. III-A, steps 1-4).

The pipeline of the paper, on the snap-fit's rendered ``table_cam`` image (a calibrated pinhole
camera fixed in the world above the table):

1. **Threshold + morphological closing**: the red marker disc's pixels (HSV threshold, red hue wraps
   around 0), closed with an elliptic kernel (fills specular holes and the anti-aliased rim).
2. **Canny + Hough circles** (OpenCV): ``cv2.HoughCircles`` (gradient method) on the blurred closed
   mask, radius range from the marker's known size and the camera distance; each candidate must lie
   on the mask's Canny edges (perimeter coverage). Clutter -- discs of the same radius and colour on
   the table (seed 002 Fig. 16) -- makes any circle a candidate, so each one is **verified** against
   the base it implies: the orange latches must appear where that base would put them (both
   sides). When no candidate passes, Hough runs again with a lower accumulator threshold
   (``param2``), up to ``max_hough_calls``; the chosen circle's centre is refined by the image
   moments of its closed-mask blob (sub-pixel).
3. **Pinhole back-projection** with the env's own intrinsics ``K`` and world-from-camera pose
   (:meth:`lfd_torch.sim.tasks.SnapFitEnv.camera_parameters`): the pixel ray meets the marker's plane
   (the table top + the disc's thickness); the base centre is the marker position minus its known
   offset in the base frame (base yaw 0: one circle gives no yaw).

:class:`CameraNoise` degrades an image (Gaussian pixel noise, Gaussian blur, a lighting gain and
offset) to measure the pipeline's robustness. Images are (H, W, 3) uint8 RGB.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

__all__ = [
    "CameraNoise",
    "LocalizerConfig",
    "Localization",
    "BaseLocalizer",
    "pixel_to_plane",
    "project_points",
]


@dataclass(frozen=True)
class CameraNoise:
    """A noisy camera: ``img' = clip(gain * blur(img) + offset + N(0, pixel_sigma^2))``.

    :param pixel_sigma: std of additive Gaussian noise per pixel and channel [intensity levels].
    :param blur_sigma: std of the Gaussian blur [px] (0: none).
    :param gain: lighting gain (< 1 darker). :param offset: lighting offset [levels].
    """

    pixel_sigma: float = 0.0
    blur_sigma: float = 0.0
    gain: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.pixel_sigma < 0 or self.blur_sigma < 0 or self.gain <= 0:
            raise ValueError(f"CameraNoise needs pixel_sigma >= 0, blur_sigma >= 0, gain > 0: {self}")

    def apply(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The degraded image (H, W, 3) uint8 (a new array)."""
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"need an (H, W, 3) uint8 image, got {img.shape} {img.dtype}")
        out = img.astype(np.float32)
        if self.blur_sigma > 0:
            out = cv2.GaussianBlur(out, (0, 0), self.blur_sigma)
        out = self.gain * out + self.offset
        if self.pixel_sigma > 0:
            out = out + rng.normal(0.0, self.pixel_sigma, size=out.shape).astype(np.float32)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class LocalizerConfig:
    """Settings of :class:`BaseLocalizer` (defaults fit the snap-fit's marker, latches and camera).

    :param marker_radius: the disc's radius [m]. :param marker_offset: the disc's centre in the base
        frame (x, y) [m]. :param marker_height: the disc's top above the table [m].
    :param latch_offsets: base-frame (x, y) [m] of points on the two latches (seen from above).
    :param red_hue: hue half-width around 0 (OpenCV's 0-179 scale); :param min_saturation / min_value:
        of the red and the orange masks. :param orange_hue: (low, high) hue of the latches.
    :param close_kernel: the closing's elliptic kernel size [px].
    :param canny: (low, high) Canny thresholds. :param dp / param1 / param2: ``cv2.HoughCircles``;
        ``param2`` is lowered by ``param2_step`` per extra call, down to ``param2_min``.
    :param radius_tolerance: the Hough radius range is the expected radius times (1 -+ this).
    :param min_edge_coverage: fraction of a candidate's perimeter on (dilated) Canny edges.
    :param min_latch_fraction: orange fraction in the window around each predicted latch point.
    :param max_hough_calls: bound on the global Hough calls.
    """

    marker_radius: float = 0.006
    marker_offset: tuple[float, float] = (0.0, 0.034)
    marker_height: float = 0.0004
    latch_offsets: tuple[tuple[float, float], ...] = ((0.0265, 0.0), (-0.0265, 0.0))
    red_hue: int = 8
    orange_hue: tuple[int, int] = (9, 22)
    min_saturation: int = 120
    min_value: int = 60
    close_kernel: int = 5
    canny: tuple[int, int] = (50, 150)
    dp: float = 1.0
    param1: float = 100.0
    param2: float = 14.0
    param2_step: float = 3.0
    param2_min: float = 5.0
    radius_tolerance: float = 0.3
    min_edge_coverage: float = 0.5
    min_latch_fraction: float = 0.3
    max_hough_calls: int = 4


@dataclass
class Localization:
    """One localisation: the base centre in the world (robot) frame and how it was found.

    :ivar position: (3,) base centre [m] (z: the table plane of the base's origin, from the calibration).
    :ivar marker_pixel: (2,) refined marker centre (u, v) [px]. :ivar radius_px: Hough radius [px].
    :ivar hough_calls: global Hough calls made (plus one refinement). :ivar candidates: circles seen.
    :ivar rejected: candidates that failed the checks. :ivar first_pick_correct: whether the strongest
        circle of the first call was the one chosen (a naive single-call detector's answer).
    :ivar seconds: wall time of the localisation. :ivar found: False when no circle passed.
    """

    position: np.ndarray
    marker_pixel: np.ndarray
    radius_px: float
    hough_calls: int
    candidates: int
    rejected: int
    first_pick_correct: bool
    seconds: float
    found: bool = True
    extras: dict[str, Any] = field(default_factory=dict)


def project_points(points: np.ndarray, k: np.ndarray, t_world_cam: np.ndarray) -> np.ndarray:
    """World points (N, 3) -> pixels (N, 2) with the env's camera model (MuJoCo camera frame x right,
    y up, looking along -z; ``K`` in the OpenCV convention on ``[x, -y, -z]``)."""
    p = np.atleast_2d(np.asarray(points, float))
    r, c = t_world_cam[:3, :3], t_world_cam[:3, 3]
    pc = (p - c) @ r  # camera-frame coordinates (N, 3)
    cv = np.stack([pc[:, 0], -pc[:, 1], -pc[:, 2]], axis=1)
    uvw = cv @ np.asarray(k, float).T
    return uvw[:, :2] / uvw[:, 2:3]


def pixel_to_plane(uv: np.ndarray, k: np.ndarray, t_world_cam: np.ndarray, plane_z: float) -> np.ndarray:
    """Back-project pixels (N, 2) onto the world plane ``z = plane_z``: (N, 3) [m].

    :raises ValueError: a ray parallel to (or pointing away from) the plane.
    """
    uv = np.atleast_2d(np.asarray(uv, float))
    ones = np.ones((uv.shape[0], 1))
    d_cv = np.hstack([uv, ones]) @ np.linalg.inv(np.asarray(k, float)).T  # (N, 3), z = 1
    d_cam = np.stack([d_cv[:, 0], -d_cv[:, 1], -d_cv[:, 2]], axis=1)
    r, c = t_world_cam[:3, :3], t_world_cam[:3, 3]
    d_world = d_cam @ r.T
    s = (plane_z - c[2]) / d_world[:, 2]
    if not np.all(np.isfinite(s) & (s > 0)):
        raise ValueError("a pixel ray does not meet the plane in front of the camera")
    return c + s[:, None] * d_world


class BaseLocalizer:
    """The base's position from one image (module docstring).

    :param k: (3, 3) intrinsics [px]; :param t_world_cam: (4, 4) world-from-camera pose (MuJoCo
        camera frame); both from :meth:`~lfd_torch.sim.tasks.SnapFitEnv.camera_parameters`.
    :param table_z: world height of the table top [m] (the marker lies on it).
    :param base_z: world height of the base frame's origin [m] (the returned position's z).
    :param config: :class:`LocalizerConfig`.
    """

    def __init__(
        self,
        k: np.ndarray,
        t_world_cam: np.ndarray,
        *,
        table_z: float = 0.0,
        base_z: float = 0.008,
        config: LocalizerConfig | None = None,
    ) -> None:
        self.k = np.asarray(k, float)
        self.t_world_cam = np.asarray(t_world_cam, float)
        if self.k.shape != (3, 3) or self.t_world_cam.shape != (4, 4):
            raise ValueError(
                f"need K (3, 3) and T_world_cam (4, 4), got {self.k.shape}, {self.t_world_cam.shape}"
            )
        self.table_z = float(table_z)
        self.base_z = float(base_z)
        self.cfg = config or LocalizerConfig()
        self.plane_z = self.table_z + self.cfg.marker_height
        depth = self.t_world_cam[2, 3] - self.plane_z
        #: expected marker radius in the image [px] (near the optical axis)
        self.radius_px = float(self.k[1, 1] * self.cfg.marker_radius / depth)

    # ------------------------------------------------------------------ masks
    def masks(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closed red mask, its Canny edges and the orange (latch) mask, each (H, W) uint8."""
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"need an (H, W, 3) uint8 RGB image, got {img.shape} {img.dtype}")
        c = self.cfg
        hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
        h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        sv = (s >= c.min_saturation) & (v >= c.min_value)
        red = ((h <= c.red_hue) | (h >= 180 - c.red_hue)) & sv
        orange = (h >= c.orange_hue[0]) & (h <= c.orange_hue[1]) & sv
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.close_kernel, c.close_kernel))
        closed = cv2.morphologyEx(red.astype(np.uint8) * 255, cv2.MORPH_CLOSE, kernel)
        edges = cv2.Canny(closed, c.canny[0], c.canny[1])
        return closed, edges, orange.astype(np.uint8) * 255

    # ------------------------------------------------------------------ checks
    def _edge_coverage(self, edges: np.ndarray, u: float, v: float, r: float) -> float:
        dil = cv2.dilate(edges, np.ones((3, 3), np.uint8))
        ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        uu = np.clip(np.rint(u + r * np.cos(ang)).astype(int), 0, edges.shape[1] - 1)
        vv = np.clip(np.rint(v + r * np.sin(ang)).astype(int), 0, edges.shape[0] - 1)
        return float(np.mean(dil[vv, uu] > 0))

    def _latch_fraction(self, orange: np.ndarray, base_xy: np.ndarray) -> float:
        """Smallest orange fraction over the windows at the latch points the base would have."""
        c = self.cfg
        pts = np.array(
            [[base_xy[0] + dx, base_xy[1] + dy, self.base_z + 0.012] for dx, dy in c.latch_offsets]
        )
        uv = project_points(pts, self.k, self.t_world_cam)
        w = max(2, int(round(0.003 * self.radius_px / c.marker_radius)))  # +-3 mm window
        fr = []
        for u, v in uv:
            iu, iv = int(round(u)), int(round(v))
            win = orange[max(iv - w, 0) : iv + w + 1, max(iu - w, 0) : iu + w + 1]
            fr.append(float(np.mean(win > 0)) if win.size else 0.0)
        return min(fr)

    def _base_from_pixel(self, uv: np.ndarray) -> np.ndarray:
        # OpenCV's centres and moments are in pixel indices (pixel i's centre at i); K maps to
        # continuous image coordinates, where pixel i spans [i, i + 1): +0.5 px (0.34 mm here)
        m = pixel_to_plane(np.asarray(uv, float)[None] + 0.5, self.k, self.t_world_cam, self.plane_z)[0]
        ox, oy = self.cfg.marker_offset
        return np.array([m[0] - ox, m[1] - oy, self.base_z])

    def _refine(self, closed: np.ndarray, u: float, v: float, r: float) -> np.ndarray:
        """Centroid of the closed-mask blob inside 1.3 radii of the Hough centre (sub-pixel)."""
        h, w = closed.shape
        rr = int(np.ceil(1.3 * r))
        u0, v0 = max(int(u) - rr, 0), max(int(v) - rr, 0)
        roi = closed[v0 : min(int(v) + rr + 1, h), u0 : min(int(u) + rr + 1, w)]
        yy, xx = np.mgrid[: roi.shape[0], : roi.shape[1]]
        roi = np.where((xx + u0 - u) ** 2 + (yy + v0 - v) ** 2 <= (1.3 * r) ** 2, roi, 0)
        mom = cv2.moments(roi, binaryImage=True)
        if mom["m00"] <= 0:
            return np.array([u, v])
        return np.array([u0 + mom["m10"] / mom["m00"], v0 + mom["m01"] / mom["m00"]])

    # ------------------------------------------------------------------ main
    def locate(self, image: np.ndarray) -> Localization:
        """Localise the base in ``image`` (H, W, 3) uint8 RGB (module docstring)."""
        t0 = time.perf_counter()
        c = self.cfg
        closed, edges, orange = self.masks(image)
        blurred = cv2.GaussianBlur(closed, (5, 5), 1.0)
        rmin = int(np.floor(self.radius_px * (1 - c.radius_tolerance)))
        rmax = int(np.ceil(self.radius_px * (1 + c.radius_tolerance)))
        calls = seen = rejected = 0
        first_strongest: np.ndarray | None = None
        param2 = c.param2
        chosen: tuple[float, float, float] | None = None
        while calls < c.max_hough_calls and chosen is None and param2 >= c.param2_min:
            calls += 1
            circles = cv2.HoughCircles(
                blurred, cv2.HOUGH_GRADIENT, dp=c.dp, minDist=1.5 * self.radius_px,
                param1=c.param1, param2=param2, minRadius=max(rmin, 1), maxRadius=rmax,
            )  # fmt: skip
            param2 -= c.param2_step
            if circles is None:
                continue
            circ = circles[0]
            if first_strongest is None:
                first_strongest = circ[0].copy()
            for u, v, r in circ:
                seen += 1
                if self._edge_coverage(edges, u, v, r) < c.min_edge_coverage:
                    rejected += 1
                    continue
                base = self._base_from_pixel(self._refine(closed, u, v, r))
                if self._latch_fraction(orange, base[:2]) < c.min_latch_fraction:
                    rejected += 1
                    continue
                chosen = (float(u), float(v), float(r))
                break
        if chosen is None:
            return Localization(
                np.full(3, np.nan), np.full(2, np.nan), float("nan"), calls, seen, rejected, False,
                time.perf_counter() - t0, found=False,
            )  # fmt: skip
        uv = self._refine(closed, *chosen)
        first_ok = first_strongest is not None and bool(
            np.hypot(first_strongest[0] - chosen[0], first_strongest[1] - chosen[1]) < 1.0
        )
        return Localization(
            self._base_from_pixel(uv),
            uv,
            chosen[2],
            calls,
            seen,
            rejected,
            first_ok,
            time.perf_counter() - t0,
        )
