"""Station coordinates along a reference line: each 2D point as ``(s, d)``, the arc length of its
foot on the line and its signed distance from it (positive to the left of the line's direction),
and back. The line is continued straight beyond both ends, so points before its start get a
negative ``s`` and points past its end an ``s`` beyond its length, which is how a line that is
being extended by new observations is followed."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from geometry.polyline import arc_length, resample_by_arc_length

#: Spacing (m) of the dense copy of the reference the nearest-vertex search runs on.
DENSE_SPACING = 0.5


class StationFrame:
    """``(s, d)`` coordinates along ``reference`` ``(M, 2+)`` (only x and y are used)."""

    def __init__(self, reference: np.ndarray):
        ref = np.asarray(reference, dtype=float)[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(ref, axis=0), axis=1) > 1e-6])
        ref = ref[keep]
        if len(ref) < 2:
            raise ValueError("a station frame needs a reference line of two distinct points")
        self.dense = resample_by_arc_length(ref, DENSE_SPACING)
        self.s = arc_length(self.dense)
        self.length = float(self.s[-1])
        seg = np.diff(self.dense, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._unit = seg / self._seg_len[:, None]
        self._tree = cKDTree(self.dense)

    def near(self, points: np.ndarray, radius: float) -> bool:
        """Whether any of ``points`` lies within ``radius`` of the reference (a quick test,
        on its dense vertices, before ``project``)."""
        p = np.asarray(points, dtype=float)[:, :2]
        dist, _ = self._tree.query(p, distance_upper_bound=radius + DENSE_SPACING)
        return bool(np.isfinite(dist).any())

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(s, d)`` of each point ``(N, 2+)``: its nearest point on the two segments beside
        its nearest dense vertex (the first and last segments continued without end)."""
        p = np.asarray(points, dtype=float)[:, :2]
        if len(p) == 0:
            return np.zeros(0), np.zeros(0)
        _, k = self._tree.query(p)
        n_seg = len(self._unit)
        best_s = np.zeros(len(p))
        best_d = np.full(len(p), np.inf)
        for seg in (np.clip(k - 1, 0, n_seg - 1), np.clip(k, 0, n_seg - 1)):
            rel = p - self.dense[seg]
            along = (rel * self._unit[seg]).sum(1)
            lo = np.where(seg == 0, -np.inf, 0.0)
            hi = np.where(seg == n_seg - 1, np.inf, self._seg_len[seg])
            along = np.clip(along, lo, hi)
            foot = self.dense[seg] + along[:, None] * self._unit[seg]
            off = p - foot
            dist = np.linalg.norm(off, axis=1)
            side = np.sign(self._unit[seg, 0] * off[:, 1] - self._unit[seg, 1] * off[:, 0])
            better = dist < np.abs(best_d)
            best_s = np.where(better, self.s[seg] + along, best_s)
            best_d = np.where(better, np.where(side == 0, 1.0, side) * dist, best_d)
        return best_s, best_d

    def point(self, s: np.ndarray, d: np.ndarray | float = 0.0) -> np.ndarray:
        """The 2D points ``(N, 2)`` at stations ``s`` and signed offsets ``d``."""
        s = np.asarray(s, dtype=float)
        seg = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self._unit) - 1)
        along = s - self.s[seg]
        unit = self._unit[seg]
        left = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
        d = np.asarray(d, dtype=float)[..., None]
        return self.dense[seg] + along[:, None] * unit + d * left
