"""Placing a segment's visual odometry in the world: the rigid (optionally scaled) transform
that best lays the chained ego positions over the GPS fixes in a local ENU frame.

The transform is a rotation about the vertical (the odometry's z is already up: the ego
frame's), a horizontal scale and a 3D translation, so the GPS can shift or turn the
trajectory but never bend it. Fixes are matched to the odometry by time. Outlying fixes
(multipath jumps) are found by RANSAC over pairs of fixes and then the fit is refined by
iteratively reweighted least squares with Huber weights (Umeyama's closed form in the plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HUBER_M = 2.0  # residual (m) beyond which a fix's weight falls as 1/r
INLIER_M = 8.0  # RANSAC's inlier distance (m): several times a consumer receiver's noise
RANSAC_TRIALS = 200


@dataclass(frozen=True)
class Alignment:
    T_enu_from_odom: np.ndarray  # (4, 4): yaw rotation times scale, then translation
    scale: float
    yaw_rad: float
    inliers: np.ndarray  # (K,) bool over the fixes used
    rms_m: float  # horizontal residual over the inliers

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Odometry-frame points ``(n, 3)`` in ENU."""
        T = self.T_enu_from_odom
        return np.asarray(points, dtype=float) @ T[:3, :3].T + T[:3, 3]


def _similarity_2d(a: np.ndarray, b: np.ndarray, w: np.ndarray, with_scale: bool):
    """``s, R (2x2), t`` minimising the weighted squared distance of ``s R a + t`` to ``b``
    (Umeyama 1991, weighted)."""
    w = w / w.sum()
    ma, mb = w @ a, w @ b
    da, db = a - ma, b - mb
    cov = (db * w[:, None]).T @ da
    U, S, Vt = np.linalg.svd(cov)
    D = np.diag([1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    var = w @ (da**2).sum(1)
    s = float(np.trace(np.diag(S) @ D) / var) if with_scale and var > 0 else 1.0
    return s, R, mb - s * R @ ma


def align_to_gps(
    odom_t: np.ndarray,
    odom_xyz: np.ndarray,
    gps_t: np.ndarray,
    gps_enu: np.ndarray,
    with_scale: bool = True,
    seed: int = 0,
) -> Alignment:
    """The transform from the odometry frame (positions ``odom_xyz (N, 3)`` at times
    ``odom_t``) to ENU that lays it over the fixes ``gps_enu (K, 3)`` at ``gps_t``."""
    odom_t, gps_t = np.asarray(odom_t, float), np.asarray(gps_t, float)
    inside = (gps_t >= odom_t[0]) & (gps_t <= odom_t[-1])
    if inside.sum() < 3:
        raise ValueError("fewer than three GPS fixes fall within the trajectory's time span")
    a = np.stack([np.interp(gps_t[inside], odom_t, odom_xyz[:, i]) for i in range(3)], 1)
    b = np.asarray(gps_enu, float)[inside]
    if np.ptp(a[:, :2], axis=0).max() < 1.0:
        raise ValueError("the vehicle moved less than a metre: its heading cannot be fitted")
    rng = np.random.default_rng(seed)
    best = np.zeros(len(a), dtype=bool)
    for _ in range(RANSAC_TRIALS):
        i, j = rng.choice(len(a), 2, replace=False)
        if np.linalg.norm(a[i, :2] - a[j, :2]) < 1.0:
            continue
        s, R, t = _similarity_2d(a[[i, j], :2], b[[i, j], :2], np.ones(2), with_scale)
        inliers = np.linalg.norm(s * a[:, :2] @ R.T + t - b[:, :2], axis=1) < INLIER_M
        if inliers.sum() > best.sum():
            best = inliers
    if not best.any():  # no pair far enough apart was drawn: start from every fix
        best[:] = True
    w = best.astype(float)
    for _ in range(10):
        s, R, t = _similarity_2d(a[:, :2], b[:, :2], w + 1e-12, with_scale)
        r = np.linalg.norm(s * a[:, :2] @ R.T + t - b[:, :2], axis=1)
        w = best * np.minimum(1.0, HUBER_M / np.maximum(r, 1e-9))
    dz = b[best, 2] - a[best, 2]
    T = np.eye(4)
    T[:2, :2] = s * R
    T[2, 2] = 1.0
    T[:2, 3] = t
    T[2, 3] = float(np.median(dz))
    rms = float(np.sqrt(np.mean(r[best] ** 2)))
    return Alignment(T, s, float(np.arctan2(R[1, 0], R[0, 0])), best, rms)
