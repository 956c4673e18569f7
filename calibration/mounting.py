"""The camera's mounting from what the networks see: height, pitch and roll from a robust plane
fit to the road's metric 3-D points, yaw from the direction of travel in the camera frame.

Angles follow ``geometry.camera.mount_rotation``: pitch > 0 looks down, roll > 0 lowers the
camera's right side, yaw > 0 looks left of the driving direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.camera import mount_rotation

MAD_TO_SIGMA = 1.4826  # the median absolute deviation of a normal distribution, in sigmas


@dataclass(frozen=True)
class RobustValue:
    """The median of per-frame estimates and their spread (scaled MAD, same unit)."""

    value: float
    spread: float
    count: int


def robust_value(samples) -> RobustValue:
    x = np.asarray(samples, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return RobustValue(float("nan"), float("nan"), 0)
    med = float(np.median(x))
    return RobustValue(med, float(MAD_TO_SIGMA * np.median(np.abs(x - med))), len(x))


@dataclass(frozen=True)
class GroundPlane:
    """The road plane in the camera frame: ``normal . p + height = 0``, normal pointing up
    (towards the camera), so ``height`` is the camera's distance above the road (m)."""

    normal: np.ndarray  # (3,)
    height: float
    inlier_fraction: float

    @property
    def pitch(self) -> float:
        """Radians; > 0 when the optical axis points below the horizon."""
        return float(np.arcsin(np.clip(-self.normal[2], -1.0, 1.0)))

    @property
    def roll(self) -> float:
        """Radians; > 0 when the camera's right side is lower."""
        return float(np.arctan2(-self.normal[0], -self.normal[1]))


def fit_ground_plane(
    points_cam: np.ndarray, threshold: float = 0.05, iterations: int = 200, seed: int = 0
) -> GroundPlane | None:
    """RANSAC plane through ``(N, 3)`` road points (camera frame, metres), refined by least
    squares on its inliers. ``threshold`` is the inlier distance (m). None without a plane."""
    p = np.asarray(points_cam, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < 3:
        return None
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(p), (iterations, 3))
    a, b, c = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    n, a = n[ok] / norm[ok, None], a[ok]
    d = -(n * a).sum(axis=1)
    counts = (np.abs(p @ n.T + d) < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = np.abs(p @ n[best] + d[best]) < threshold
    for _ in range(3):  # least-squares refinement on the inliers, then re-select them
        q = p[inliers]
        centre = q.mean(axis=0)
        normal = np.linalg.svd(q - centre, full_matrices=False)[2][-1]
        offset = -float(normal @ centre)
        inliers = np.abs(p @ normal + offset) < threshold
        if inliers.sum() < 3:
            return None
    if offset < 0:  # make the normal point towards the camera (the origin)
        normal, offset = -normal, -offset
    return GroundPlane(normal, offset, float(inliers.mean()))


def yaw_from_travel(direction_cam: np.ndarray, pitch: float, roll: float) -> float:
    """Yaw offset (rad) of a camera whose frame sees the car move along ``direction_cam``
    (a translation between two frames while driving straight), given its pitch and roll."""
    w = mount_rotation(pitch, roll, 0.0) @ np.asarray(direction_cam, dtype=float)
    return float(np.arctan2(w[0], w[1]))
