"""The road plane from how the road moves between two frames driven straight.

Road points move by the homography the plane induces, K (I - t n^T / h) K^-1 for a camera
that moved by ``t`` without turning; with ``t`` known in metres (the GPS distance along the
direction of travel), the plane's normal n and the camera's height h above it follow from
the flow alone. This is the "plane fit to the metric depth of the road region" with the depth
left implicit: fitting in pixels rather than to triangulated points keeps the noise of points
near the focus of expansion (tiny flow, huge depth error) from tilting the plane, and the
networks' depth (0.28 AbsRel on the calibration benchmark) from setting the height.

Points not on the road (kerbs, cars, verges) are rejected by RANSAC over four-point
homographies before the plane is refined.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from calibration.mounting import GroundPlane
from geometry.camera import PinholeCamera

RANSAC_ROUNDS = 200
INLIER_PX = 1.0
MIN_INLIERS = 10
ROAD_BELOW = 0.12  # road points lie this fraction of the height below the focus of expansion
ROAD_BAND = (0.15, 0.85)  # and within this span of the width
MAX_TILT = np.radians(20.0)  # a road plane pitched or rolled further is another plane


def road_tracks(target_px, foe_px, width: int, height: int) -> np.ndarray:
    """Mask of the tracks in the image region where the road usually is."""
    u, v = target_px[:, 0], target_px[:, 1]
    return (
        (v > foe_px[1] + ROAD_BELOW * height)
        & (u > ROAD_BAND[0] * width)
        & (u < ROAD_BAND[1] * width)
    )


def _homography(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The DLT homography ``(3, 3)`` taking points ``a (N, 2)`` to ``b``, N >= 4."""
    x, y, u, v = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    rows = np.concatenate(
        [
            np.stack([x, y, one, zero, zero, zero, -u * x, -u * y, -u], 1),
            np.stack([zero, zero, zero, x, y, one, -v * x, -v * y, -v], 1),
        ]
    )
    return np.linalg.svd(rows)[2][-1].reshape(3, 3)


def _transfer_error(H: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    p = np.column_stack([a, np.ones(len(a))]) @ H.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.linalg.norm(p[:, :2] / p[:, 2:] - b, axis=1)


def plane_inliers(a: np.ndarray, b: np.ndarray, seed: int = 0) -> np.ndarray:
    """Mask of the tracks that follow the dominant homography (RANSAC, ``INLIER_PX``)."""
    rng = np.random.default_rng(seed)
    best = np.zeros(len(a), bool)
    if len(a) < MIN_INLIERS:
        return best
    for _ in range(RANSAC_ROUNDS):
        pick = rng.choice(len(a), 4, replace=False)
        inliers = _transfer_error(_homography(a[pick], b[pick]), a, b) < INLIER_PX
        if inliers.sum() > best.sum():
            best = inliers
    return best


def _normal(pitch: float, roll: float) -> np.ndarray:
    """The road's up normal in the camera frame of a camera with this pitch (> 0 looking
    down) and roll (> 0 lowering its right side), as ``GroundPlane`` reads them."""
    return np.array([-np.sin(roll) * np.cos(pitch), -np.cos(roll) * np.cos(pitch), -np.sin(pitch)])


def road_plane(
    target_px: np.ndarray,
    source_px: np.ndarray,
    camera: PinholeCamera,
    travel_m: np.ndarray,
    seed: int = 0,
) -> GroundPlane | None:
    """The road plane seen by road tracks of a straight pair, the camera having moved by
    ``travel_m (3,)`` (camera frame of the target, metres); None if too few tracks agree."""
    keep = plane_inliers(target_px, source_px, seed)
    if keep.sum() < MIN_INLIERS:
        return None
    a, b = target_px[keep], source_px[keep]
    rays = camera.backproject(a, np.ones(len(a)))

    def residual(x: np.ndarray) -> np.ndarray:
        n = _normal(x[0], x[1])
        along = rays @ n
        depth = np.where(along < -1e-6, -x[2] / np.minimum(along, -1e-6), 1e3)
        moved, _ = camera.project(rays * depth[:, None] - travel_m)
        return np.nan_to_num(moved - b, nan=50.0).ravel()

    fit = least_squares(
        residual, [0.0, 0.0, 1.5], loss="soft_l1", f_scale=0.5, x_scale=[0.01, 0.01, 0.1]
    )
    pitch, roll, height = fit.x
    # Not the road: a wall, a car's back or the kerb's face (real footage has few road
    # corners, and the dominant homography can be another plane's).
    if not 0.2 < height < 10.0 or max(abs(pitch), abs(roll)) > MAX_TILT:
        return None
    return GroundPlane(_normal(pitch, roll), float(height), float(keep.mean()))
