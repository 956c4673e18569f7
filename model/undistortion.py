"""Frames with radial lens distortion resampled to the pinhole camera they would have had.

Brown's radial model as the simulator renders it (``sim.lens``) and OpenCV states it: a
pinhole point at normalised radius r appears at r (1 + k1 r^2 + k2 r^4). The undistorted
frame keeps the same size and intrinsics ``K``, so the lane network's anchors project into it
with ``K`` alone. Pixel centres sit at +0.5 here (as in ``geometry.camera``) and at integers in
OpenCV, so ``K``'s principal point moves by half a pixel on the way in.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np


@lru_cache(maxsize=32)
def _maps(K: tuple[float, ...], k1: float, k2: float, width: int, height: int):
    Kcv = np.array(K, dtype=float).reshape(3, 3)
    Kcv[0, 2] -= 0.5
    Kcv[1, 2] -= 0.5
    coeffs = np.array([k1, k2, 0.0, 0.0])
    return cv2.initUndistortRectifyMap(
        Kcv, coeffs, None, Kcv, (width, height), cv2.CV_32FC1
    )  # fmt: skip


def undistort_image(
    image: np.ndarray, K: np.ndarray, distortion: tuple[float, float]
) -> np.ndarray:
    """``image (H, W[, 3])`` seen through a lens with radial ``distortion = (k1, k2)``, as the
    pinhole camera ``K`` of the same size would have seen it (bilinear; pixels whose source
    lies outside the frame repeat its edge). A pinhole ``distortion`` returns ``image``."""
    if not any(distortion):
        return image
    h, w = image.shape[:2]
    key = tuple(float(v) for v in np.asarray(K, dtype=float).ravel())
    map_x, map_y = _maps(key, float(distortion[0]), float(distortion[1]), w, h)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
