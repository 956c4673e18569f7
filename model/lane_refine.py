"""A second stage for detected lanes: each proposal is pulled onto the image's own evidence of
paint, searched for in the full-resolution frame and lifted back into 3D with the camera.

The network sees a 256x160 copy of the frame; a 15 cm line 20 m ahead is about a pixel wide
there and several in a 1280x720 frame. For sample points along a proposal (every
``STEP_M`` up to ``MAX_RANGE_M`` ahead) the image row through the point's projection is
searched within ``SEARCH_M`` either side for the strongest ridge: a band as wide as the paint
should be at that distance, brighter than the road on both sides by at least ``MIN_CONTRAST``
grey levels, its centre found to a sub-pixel by a parabola. Each ridge is lifted onto the
horizontal plane at the proposal's height there, giving a lateral correction; a straight line
fitted robustly to the corrections against distance moves the whole lane, kept only where
enough samples agree (``MIN_SUPPORT``, ``MAX_SPREAD_M``). Kerbs carry no paint and are left as
they are.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from geometry.camera import project_with, projection_image_from_ego
from geometry.transforms import se3_inverse
from model.lane_decode import DetectedLane

STEP_M = 2.0
MAX_RANGE_M = 45.0
SEARCH_M = 1.0
PAINT_M = 0.15
MIN_CONTRAST = 6
MIN_SUPPORT = 5
MAX_SPREAD_M = 0.2
MAX_SHIFT_M = 0.8
KERBS = (20, 21)


def _ridge(sums: np.ndarray, u0: float, reach: float, half: float) -> float | None:
    """Sub-pixel position of the strongest paint-like ridge within ``reach`` pixels of ``u0``
    in an image row given by its running sums ``sums`` (``W + 1``, a leading zero), or None."""
    W = len(sums) - 1
    h = max(1, round(half))
    lo, hi = int(np.floor(u0 - reach)), int(np.ceil(u0 + reach)) + 1
    if lo - 3 * h - 1 < 0 or hi + 3 * h + 1 > W:
        return None
    u = np.arange(lo, hi)

    def box(centre):  # mean of the band [centre - h, centre + h]
        return (sums[centre + h + 1] - sums[centre - h]) / (2 * h + 1)

    resp = box(u) - 0.5 * (box(u - 2 * h - 1) + box(u + 2 * h + 1))
    k = int(np.argmax(resp))
    if resp[k] < MIN_CONTRAST or k == 0 or k == len(resp) - 1:
        return None
    a, b, d = resp[k - 1], resp[k], resp[k + 1]
    denom = a - 2 * b + d
    offset = 0.5 * (a - d) / denom if denom < 0 else 0.0
    return float(u[k] + offset + 0.5)  # pixel centres at +0.5


def _lift(K_inv, R_ego_from_cam, t_ego_cam, u: float, v: float, z: float) -> np.ndarray | None:
    """The ego point on the plane ``z`` seen at pixel ``(u, v)``."""
    ray = R_ego_from_cam @ (K_inv @ np.array([u, v, 1.0]))
    if abs(ray[2]) < 1e-6:
        return None
    s = (z - t_ego_cam[2]) / ray[2]
    return t_ego_cam + s * ray if s > 0 else None


def refine_lane(
    row_sums: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lane: DetectedLane
) -> DetectedLane:
    """``lane`` moved onto the paint of the full frame the camera ``K`` sees (given by the
    running sums along its rows, ``(H, W + 1)``), or as it was where the paint does not
    agree."""
    if lane.category in KERBS or len(lane.points) < 2:
        return lane
    pts = lane.points
    y = np.arange(max(pts[0, 1], 3.0), min(pts[-1, 1], MAX_RANGE_M), STEP_M)
    if len(y) < MIN_SUPPORT:
        return lane
    x, z = np.interp(y, pts[:, 1], pts[:, 0]), np.interp(y, pts[:, 1], pts[:, 2])
    T_ego_from_cam = se3_inverse(T_cam_from_ego)
    R, t = T_ego_from_cam[:3, :3], T_ego_from_cam[:3, 3]
    K_inv = np.linalg.inv(K)
    uv, depth = project_with(projection_image_from_ego(K, T_cam_from_ego), np.stack([x, y, z], 1))
    fx = K[0, 0]
    H = row_sums.shape[0]
    ys, shifts = [], []
    for (u, v), zc, yi, zi in zip(uv, depth, y, z):
        if zc < 1.0:
            continue
        row = int(np.floor(v))
        if not 0 <= row < H:
            continue
        found = _ridge(row_sums[row], u, fx * SEARCH_M / zc, 0.5 * fx * PAINT_M / zc)
        if found is None:
            continue
        p = _lift(K_inv, R, t, found, row + 0.5, zi)
        if p is not None:
            ys.append(yi)
            shifts.append(p[0] - np.interp(p[1], y, x))
    if len(shifts) < MIN_SUPPORT:
        return lane
    ys, shifts = np.array(ys), np.array(shifts)
    fit = _robust_line(ys, shifts)
    if fit is None:
        return lane
    a, b = fit
    moved = np.clip(a + b * pts[:, 1], -MAX_SHIFT_M, MAX_SHIFT_M)
    return replace(lane, points=pts + np.stack([moved, 0 * moved, 0 * moved], 1))


def _robust_line(y: np.ndarray, d: np.ndarray) -> tuple[float, float] | None:
    """``d = a + b y`` through the samples that agree: the median's inliers, refitted; None
    unless ``MIN_SUPPORT`` of them lie within ``MAX_SPREAD_M`` of the line."""
    keep = np.abs(d - np.median(d)) < 2.5 * MAX_SPREAD_M
    for _ in range(2):
        if keep.sum() < MIN_SUPPORT:
            return None
        b, a = np.polyfit(y[keep], d[keep], 1) if np.ptp(y[keep]) > 5 else (0.0, d[keep].mean())
        keep = np.abs(d - (a + b * y)) < MAX_SPREAD_M
    if keep.sum() < MIN_SUPPORT:
        return None
    return float(a), float(b)


def refine_lanes(
    image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lanes: list[DetectedLane]
) -> list[DetectedLane]:
    """Every lane of ``image (H, W, 3) uint8`` refined (``refine_lane``)."""
    if not lanes:
        return lanes
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float64)
    row_sums = np.pad(np.cumsum(grey, axis=1), ((0, 0), (1, 0)))  # once per frame
    return [refine_lane(row_sums, K, T_cam_from_ego, lane) for lane in lanes]
