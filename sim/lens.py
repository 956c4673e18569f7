"""Radial lens distortion of a dashcam (Brown's model, k1 and k2), applied after rendering.

A distorted image is rendered as a pinhole image on a larger canvas with the same focal length
and principal point, then resampled: the pixel at distorted position p shows the pinhole pixel
``undistort(p)``. Depth stays the z of the same 3-D point, so it is resampled by nearest
neighbour, like the labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from geometry.camera import PinholeCamera


@dataclass(frozen=True)
class Lens:
    camera: PinholeCamera  # intrinsics of the distorted image
    k1: float
    k2: float
    _maps: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cam = self.camera
        u, v = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        pts = np.stack([u.ravel(), v.ravel()], 1).reshape(-1, 1, 2)
        coeffs = np.array([self.k1, self.k2, 0.0, 0.0])
        norm = cv2.undistortPoints(pts, cam.K, coeffs).reshape(-1, 2)
        margin = np.ceil(np.abs(norm * [cam.fx, cam.fy]).max(0) - [cam.cx, cam.cy]).clip(0) + 2
        mx, my = int(margin[0]), int(margin[1])
        canvas = PinholeCamera(
            cam.fx, cam.fy, cam.cx + mx, cam.cy + my, cam.width + 2 * mx, cam.height + 2 * my
        )
        # cv2.remap samples at integer pixel centres, our pixel centres sit at +0.5.
        map_x = (norm[:, 0] * cam.fx + canvas.cx - 0.5).reshape(cam.height, cam.width)
        map_y = (norm[:, 1] * cam.fy + canvas.cy - 0.5).reshape(cam.height, cam.width)
        object.__setattr__(
            self, "_maps", (canvas, map_x.astype(np.float32), map_y.astype(np.float32))
        )

    @property
    def canvas(self) -> PinholeCamera:
        """The pinhole camera to render with before :meth:`distort_image`."""
        return self._maps[0]

    def distort_image(self, image: np.ndarray, nearest: bool = False) -> np.ndarray:
        _, mx, my = self._maps
        flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.remap(image, mx, my, flags, borderMode=cv2.BORDER_REPLICATE)

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted pixel coordinates ``(N, 2)`` and z-depth ``(N,)`` of camera-frame points."""
        pts = np.asarray(points_cam, dtype=float)
        z = pts[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = pts[:, 0] / z, pts[:, 1] / z
        r2 = x * x + y * y
        scale = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
        cam = self.camera
        uv = np.stack([cam.fx * x * scale + cam.cx, cam.fy * y * scale + cam.cy], 1)
        uv[z <= 0] = np.nan
        return uv, z
