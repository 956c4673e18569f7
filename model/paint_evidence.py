"""The image's evidence of paint along lanes proposed in 3D: each sample point is projected
into the full-resolution frame, the image row through it is searched for the strongest ridge
(a band as wide as the paint should be at that distance, brighter than the road on both sides
by at least ``MIN_CONTRAST`` grey levels, its centre found to a sub-pixel by a parabola), and
the ridge is lifted back onto the horizontal plane at the sample's height.

Used by the second stage (``model.lane_refine``), which searches many lanes' samples in one
call.
"""

from __future__ import annotations

import cv2
import numpy as np

from geometry.camera import project_with, projection_image_from_ego
from geometry.transforms import se3_inverse

PAINT_M = 0.15
MIN_CONTRAST = 6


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


class PaintEvidence:
    """Ridges near sample points of lanes (ego frame: ``x`` right, ``y`` ahead, ``z`` up, and
    ``slope`` dx/dy of the lane there) in one frame seen by the camera ``K``."""

    def __init__(self, image, K, T_cam_from_ego, x, y, z, slope):
        grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float64)
        self.row_sums = np.pad(np.cumsum(grey, axis=1), ((0, 0), (1, 0)))  # once per frame
        self.K, self.x, self.y, self.z, self.slope = K, x, y, z, slope
        self.P = projection_image_from_ego(K, T_cam_from_ego)
        T = se3_inverse(T_cam_from_ego)
        self.to_ego, self.origin = T[:3, :3] @ np.linalg.inv(K), T[:3, 3]

    def search(self, pick: np.ndarray, d: np.ndarray, reach_m: float):
        """Ridges within ``reach_m`` of the samples ``pick`` moved sideways by ``d``: for those
        where one is found, the sample, the ridge's distance ahead and its lateral offset from
        the lane (not from the moved sample)."""
        y, z = self.y[pick], self.z[pick]
        uv, depth = project_with(self.P, np.stack([self.x[pick] + d, y, z], 1))
        row = np.floor(np.nan_to_num(uv[:, 1], nan=-1.0)).astype(int)
        ok = (depth >= 1.0) & (row >= 0) & (row < self.row_sums.shape[0])
        if not ok.any():
            return np.zeros(0, dtype=int), np.zeros(0), np.zeros(0)
        fx, zc = self.K[0, 0], depth[ok]
        found = _ridges(
            self.row_sums[row[ok]], uv[ok, 0], fx * reach_m / zc, 0.5 * fx * PAINT_M / zc
        )
        ray = np.stack([found, row[ok] + 0.5, np.ones(len(found))], 1) @ self.to_ego.T
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (z[ok] - self.origin[2]) / ray[:, 2]
        good = np.isfinite(found) & (np.abs(ray[:, 2]) >= 1e-6) & (s > 0)
        p = self.origin + s[good, None] * ray[good]
        at = pick[ok][good]
        lane_x = self.x[at] + self.slope[at] * (p[:, 1] - self.y[at])
        return at, p[:, 1], p[:, 0] - lane_x
