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
from geometry.openlane import KERB_CATEGORIES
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


def _ridges(sums: np.ndarray, u0: np.ndarray, reach: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Sub-pixel position of the strongest paint-like ridge within ``reach`` pixels of ``u0``
    in each of the image rows given by their running sums ``sums (n, W + 1)`` (a leading
    zero), nan where a row has none (too weak, at the window's edge, or a window that does
    not fit inside the image)."""
    W = sums.shape[1] - 1
    h = np.maximum(1, np.round(half)).astype(int)
    lo, hi = np.floor(u0 - reach).astype(int), np.ceil(u0 + reach).astype(int) + 1
    out = np.full(len(u0), np.nan)
    fits = (lo - 3 * h - 1 >= 0) & (hi + 3 * h + 1 <= W)
    if not fits.any():
        return out
    sums, lo, hi, h = sums[fits], lo[fits], hi[fits], h[fits]
    n = hi - lo  # each window's length
    u = lo[:, None] + np.arange(n.max())[None, :]
    inside = np.arange(n.max())[None, :] < n[:, None]
    u = np.where(inside, u, lo[:, None])  # padding reads a valid pixel and is masked below
    hh = h[:, None]
    rows = np.arange(len(u))[:, None]

    def box(centre):  # mean of the band [centre - h, centre + h] in each row
        return (sums[rows, centre + hh + 1] - sums[rows, centre - hh]) / (2 * hh + 1)

    resp = box(u) - 0.5 * (box(u - 2 * hh - 1) + box(u + 2 * hh + 1))
    resp = np.where(inside, resp, -np.inf)
    k = resp.argmax(1)
    i = np.arange(len(k))
    ok = (resp[i, k] >= MIN_CONTRAST) & (k > 0) & (k < n - 1)
    a = resp[i, np.maximum(k - 1, 0)]
    d = resp[i, np.minimum(k + 1, n - 1)]
    b = resp[i, k]
    denom = a - 2 * b + d
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(denom < 0, 0.5 * (a - d) / np.where(denom < 0, denom, -1.0), 0.0)
    found = np.where(ok, u[i, k] + offset + 0.5, np.nan)  # pixel centres at +0.5
    out[np.flatnonzero(fits)] = found
    return out


def refine_lane(
    row_sums: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lane: DetectedLane
) -> DetectedLane:
    """``lane`` moved onto the paint of the full frame the camera ``K`` sees (given by the
    running sums along its rows, ``(H, W + 1)``), or as it was where the paint does not
    agree."""
    if lane.category in KERB_CATEGORIES or len(lane.points) < 2:
        return lane
    pts = lane.points
    y = np.arange(max(pts[0, 1], 3.0), min(pts[-1, 1], MAX_RANGE_M), STEP_M)
    if len(y) < MIN_SUPPORT:
        return lane
    x, z = np.interp(y, pts[:, 1], pts[:, 0]), np.interp(y, pts[:, 1], pts[:, 2])
    uv, depth = project_with(projection_image_from_ego(K, T_cam_from_ego), np.stack([x, y, z], 1))
    row = np.floor(uv[:, 1]).astype(int)
    ok = (depth >= 1.0) & (row >= 0) & (row < row_sums.shape[0])
    if ok.sum() < MIN_SUPPORT:
        return lane
    fx, zc = K[0, 0], depth[ok]
    found = _ridges(row_sums[row[ok]], uv[ok, 0], fx * SEARCH_M / zc, 0.5 * fx * PAINT_M / zc)
    # Each ridge lifted onto the plane at the proposal's height there.
    T_ego_from_cam = se3_inverse(T_cam_from_ego)
    pix = np.stack([found, row[ok] + 0.5, np.ones(len(found))], 1)
    ray = pix @ (T_ego_from_cam[:3, :3] @ np.linalg.inv(K)).T
    t = T_ego_from_cam[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (z[ok] - t[2]) / ray[:, 2]
    good = np.isfinite(found) & (np.abs(ray[:, 2]) >= 1e-6) & (s > 0)
    if good.sum() < MIN_SUPPORT:
        return lane
    p = t + s[good, None] * ray[good]
    ys, shifts = y[ok][good], p[:, 0] - np.interp(p[:, 1], y, x)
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
