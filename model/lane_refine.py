"""A second stage for detected lanes: each proposal is followed along the image's own evidence
of paint, searched for in the full-resolution frame and lifted back into 3D with the camera.

The network sees a 256x160 copy of the frame; a 15 cm line 20 m ahead is about a pixel wide
there and several in a 1280x720 frame. Along a proposal, every ``STEP_M`` from ``NEAR_M`` to
``MAX_RANGE_M`` ahead (beyond its ends it is extended straight), the image row through
each sample's projection is searched for the strongest ridge: a band as wide as the paint
should be at that distance, brighter than the road on both sides by at least
``MIN_CONTRAST`` grey levels, its centre found to a sub-pixel by a parabola. Each ridge is
lifted onto the horizontal plane at the proposal's height there, giving a lateral correction.

First the lane is locked: ridges within ``SEARCH_M`` of the proposal over its first
``ACQUIRE_M`` must agree on a straight correction (``MIN_SUPPORT`` of them within
``MAX_SPREAD_M``), or the lane is left as it was. Then it is followed: each round searches
within ``TRACK_M`` of the corrected lane up to ``AHEAD_M`` beyond the ridges found so far (on
both ends), and refits the correction as a smooth piecewise-linear function of distance
(knots every ``KNOT_M``) through the ridges that agree with it; a ridge joins only while the
run of ridges has no gap longer than ``MAX_GAP_M`` (a dashed line's gaps are shorter). So a
proposal that drifts off a curving line far ahead is brought back onto it wherever the paint
can be followed, and a lane the network starts late or ends early is extended along the
paint it can follow.
Beyond the followed run the correction is held at its last value. Heights near the car are
taken from the ground plane the wheels stand on, blended into the network's own over
``FLAT_M``. Kerbs carry no paint and are left as they are.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from geometry.camera import project_with, projection_image_from_ego
from geometry.openlane import KERB_CATEGORIES
from geometry.transforms import se3_inverse
from model.lane_correction import extended, knots_over, robust_line, run_extent, smooth_fit
from model.lane_decode import DetectedLane

STEP_M = 1.0
NEAR_M = 3.0
MAX_RANGE_M = 90.0
ACQUIRE_M = 30.0
SEARCH_M = 1.0
TRACK_M = 0.3
AHEAD_M = 15.0
MAX_GAP_M = 12.0
KNOT_M = 10.0
ROUNDS = 8
PAINT_M = 0.15
MIN_CONTRAST = 6
MIN_SUPPORT = 5
MAX_SPREAD_M = 0.2
MAX_SHIFT_M = 3.0
FLAT_M = (5.0, 40.0)  # heights: the ground plane up to the first, the network's past the second
SMOOTH = 1.0  # weight of a knot's second difference against one ridge's residual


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


class _Evidence:
    """The ridges along one lane's samples: ``search`` looks for them near a corrected lane."""

    def __init__(self, row_sums, K, T_cam_from_ego, y, x, z):
        self.row_sums, self.K, self.y, self.x, self.z = row_sums, K, y, x, z
        self.P = projection_image_from_ego(K, T_cam_from_ego)
        T = se3_inverse(T_cam_from_ego)
        self.to_ego, self.origin = T[:3, :3] @ np.linalg.inv(K), T[:3, 3]

    def search(self, pick: np.ndarray, d: np.ndarray, reach_m: float):
        """Ridges near the samples ``pick`` moved sideways by ``d``: their distances ahead and
        lateral corrections (relative to the proposal), for those where one is found."""
        y, z = self.y[pick], self.z[pick]
        uv, depth = project_with(self.P, np.stack([self.x[pick] + d, y, z], 1))
        row = np.floor(np.nan_to_num(uv[:, 1], nan=-1.0)).astype(int)
        ok = (depth >= 1.0) & (row >= 0) & (row < self.row_sums.shape[0])
        if not ok.any():
            return np.zeros(0), np.zeros(0)
        fx, zc = self.K[0, 0], depth[ok]
        found = _ridges(
            self.row_sums[row[ok]], uv[ok, 0], fx * reach_m / zc, 0.5 * fx * PAINT_M / zc
        )
        ray = np.stack([found, row[ok] + 0.5, np.ones(len(found))], 1) @ self.to_ego.T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z[ok] - self.origin[2]) / ray[:, 2]
        good = np.isfinite(found) & (np.abs(ray[:, 2]) >= 1e-6) & (s > 0)
        p = self.origin + s[good, None] * ray[good]
        return p[:, 1], p[:, 0] - np.interp(p[:, 1], self.y, self.x)


def refine_lane(
    row_sums: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lane: DetectedLane
) -> DetectedLane:
    """``lane`` followed along the paint of the full frame the camera ``K`` sees (given by the
    running sums along its rows, ``(H, W + 1)``), or as it was where the paint does not
    agree."""
    if lane.category in KERB_CATEGORIES or len(lane.points) < 2:
        return lane
    pts = lane.points
    y = np.arange(NEAR_M, MAX_RANGE_M + 1e-9, STEP_M)
    if len(y) < MIN_SUPPORT:
        return lane
    slope0 = (pts[1] - pts[0]) / max(pts[1, 1] - pts[0, 1], 1e-6)  # the straight extensions
    slope1 = (pts[-1] - pts[-2]) / max(pts[-1, 1] - pts[-2, 1], 1e-6)
    below, above = y < pts[0, 1], y > pts[-1, 1]
    x, z = (
        np.where(
            below,
            pts[0, c] + slope0[c] * (y - pts[0, 1]),
            np.where(
                above, pts[-1, c] + slope1[c] * (y - pts[-1, 1]), np.interp(y, pts[:, 1], pts[:, c])
            ),
        )
        for c in (0, 2)
    )
    ev = _Evidence(row_sums, K, T_cam_from_ego, y, x, _flattened(y, z))
    first = np.flatnonzero(~below & ~above & (y <= pts[0, 1] + ACQUIRE_M))
    ys, ds = ev.search(first, np.zeros(len(first)), SEARCH_M)
    line = robust_line(ys, ds, MIN_SUPPORT, MAX_SPREAD_M) if len(ys) >= MIN_SUPPORT else None
    if line is None:
        return lane
    lo, hi, knots, values = _follow(ev, ys, ds, line)
    near = y[(y >= min(pts[0, 1], max(lo, NEAR_M))) & below]
    far = y[above & (y <= hi)]
    ext = lambda t: np.stack([np.interp(t, y, x), t, np.interp(t, y, z)], 1)  # noqa: E731
    out = np.concatenate([ext(near), pts, ext(far)])
    out[:, 0] += np.interp(out[:, 1], knots, np.clip(values, -MAX_SHIFT_M, MAX_SHIFT_M))
    out[:, 2] = _flattened(out[:, 1], out[:, 2])
    return replace(lane, points=out)


def _follow(ev: _Evidence, ys: np.ndarray, ds: np.ndarray, line: tuple[float, float]):
    """From the locked straight ``line`` through the ridges ``(ys, ds)``, the run of paint
    followed: its nearest distance, and the correction's knots and values along it."""
    a, b = line
    keep = np.abs(ds - (a + b * ys)) < MAX_SPREAD_M
    lo, hi = run_extent(ys[keep], ys[keep].min(), ys[keep].max(), MAX_GAP_M)
    values = np.array([a + b * lo, a + b * hi])
    for _ in range(ROUNDS):
        knots = knots_over(lo, hi, KNOT_M)
        values = smooth_fit(ys[keep], ds[keep], knots, SMOOTH) if hi > lo else values
        pick = np.flatnonzero((ev.y >= lo - AHEAD_M) & (ev.y <= hi + AHEAD_M))
        ys, ds = ev.search(pick, extended(ev.y[pick], knots, values), TRACK_M)
        if len(ys) < MIN_SUPPORT:
            break
        keep = np.abs(ds - extended(ys, knots, values)) < TRACK_M
        if keep.sum() < MIN_SUPPORT:
            break
        new_lo, new_hi = run_extent(ys[keep], lo, hi, MAX_GAP_M)
        if new_lo >= lo and new_hi <= hi:
            break
        lo, hi = min(lo, new_lo), max(hi, new_hi)
    if len(ys) >= MIN_SUPPORT and keep.sum() >= MIN_SUPPORT:
        inside = keep & (ys >= lo) & (ys <= hi)
        knots = knots_over(lo, hi, KNOT_M)
        if inside.sum() >= MIN_SUPPORT and hi > lo:
            values = smooth_fit(ys[inside], ds[inside], knots, SMOOTH)
    return lo, hi, knots, values


def _flattened(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Heights ``z`` blended from the ego's ground plane (``FLAT_M[0]`` ahead) to themselves
    (``FLAT_M[1]``): near the car the road is where the wheels are, and the network's heights
    there are noisier than that."""
    return z * np.clip((y - FLAT_M[0]) / (FLAT_M[1] - FLAT_M[0]), 0.0, 1.0)


def refine_lanes(
    image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lanes: list[DetectedLane]
) -> list[DetectedLane]:
    """Every lane of ``image (H, W, 3) uint8`` refined (``refine_lane``)."""
    if not lanes:
        return lanes
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float64)
    row_sums = np.pad(np.cumsum(grey, axis=1), ((0, 0), (1, 0)))  # once per frame
    return [refine_lane(row_sums, K, T_cam_from_ego, lane) for lane in lanes]
