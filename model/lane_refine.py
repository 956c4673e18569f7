"""A second stage for detected lanes: each proposal is followed along the image's own evidence
of paint, searched for in the full-resolution frame and lifted back into 3D with the camera.

The network sees a 256x160 copy of the frame; a 15 cm line 20 m ahead is about a pixel wide
there and several in a 1280x720 frame. Along a proposal, every ``STEP_M`` from ``NEAR_M`` to
``MAX_RANGE_M`` ahead (beyond its ends it is extended straight), the image row through
each sample's projection is searched for paint (``model.paint_evidence``): the ridge found,
lifted back onto the plane at the proposal's height there, gives a lateral correction.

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
``FLAT_M``. Kerbs carry no paint and are left as they are. A painted lane that cannot be
locked (no paint within ``SEARCH_M`` of it near the car) is dropped, and so is one whose
followed run lies within ``DUPLICATE_M`` of a better-supported lane's over
``DUPLICATE_OVERLAP_M``: the network's false and doubled lines, which fusion would otherwise
map beside the true ones. All lanes of a frame are searched together, one call a round.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from geometry.openlane import KERB_CATEGORIES
from model.lane_correction import extended, knots_over, robust_line, run_extent, smooth_fit
from model.lane_decode import DetectedLane
from model.paint_evidence import PaintEvidence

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
MIN_SUPPORT = 5
MAX_SPREAD_M = 0.2
MAX_SHIFT_M = 3.0
FLAT_M = (5.0, 40.0)  # heights: the ground plane up to the first, the network's past the second
SMOOTH = 1.0  # weight of a knot's second difference against one ridge's residual
DUPLICATE_M = 0.4  # median lateral gap below which two followed lanes are one
DUPLICATE_OVERLAP_M = 10.0  # over at least this much of their followed runs


@dataclass
class _Track:
    """One lane being followed: where its samples lie in the frame's evidence, the ridges that
    agree with it (``ys`` ahead, ``ds`` its lateral corrections) and the run's ends."""

    index: int  # in the frame's list of lanes
    at: slice
    ys: np.ndarray
    ds: np.ndarray
    lo: float
    hi: float
    knots: np.ndarray | None = None
    values: np.ndarray | None = None

    def fit(self) -> None:
        inside = (self.ys >= self.lo) & (self.ys <= self.hi)
        self.knots = knots_over(self.lo, self.hi, KNOT_M)
        self.values = smooth_fit(self.ys[inside], self.ds[inside], self.knots, SMOOTH)


def _samples(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x, y, z`` every ``STEP_M`` from ``NEAR_M`` to ``MAX_RANGE_M`` along the lane's
    points, carried on straight beyond its ends."""
    y = np.arange(NEAR_M, MAX_RANGE_M + 1e-9, STEP_M)
    slope0 = (pts[1] - pts[0]) / max(pts[1, 1] - pts[0, 1], 1e-6)
    slope1 = (pts[-1] - pts[-2]) / max(pts[-1, 1] - pts[-2, 1], 1e-6)
    x, z = (
        np.where(
            y < pts[0, 1],
            pts[0, c] + slope0[c] * (y - pts[0, 1]),
            np.where(
                y > pts[-1, 1],
                pts[-1, c] + slope1[c] * (y - pts[-1, 1]),
                np.interp(y, pts[:, 1], pts[:, c]),
            ),
        )
        for c in (0, 2)
    )
    return x, y, z


def refine_lanes(
    image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray, lanes: list[DetectedLane]
) -> list[DetectedLane]:
    """Every lane of ``image (H, W, 3) uint8`` followed along the paint that the camera ``K``
    sees; a painted lane with no paint in reach, or on the same paint as another, is dropped.
    Kerbs are kept as they are."""
    picked = [
        i for i, ln in enumerate(lanes) if ln.category not in KERB_CATEGORIES and len(ln.points) > 1
    ]
    if not picked:
        return lanes
    samples = [_samples(lanes[i].points) for i in picked]
    x, y, z = (np.concatenate([s[c] for s in samples]) for c in range(3))
    slope = np.concatenate([np.gradient(s[0], s[1]) for s in samples])
    ev = PaintEvidence(image, K, T_cam_from_ego, x, y, _flattened(y, z), slope)
    n = len(samples[0][1])
    owner = np.repeat(np.arange(len(picked)), n)
    start = np.array([lanes[i].points[0, 1] for i in picked])[owner]
    end = np.array([lanes[i].points[-1, 1] for i in picked])[owner]
    searched = (y >= start) & (y <= np.minimum(end, start + ACQUIRE_M))
    at, ys, ds = ev.search(np.flatnonzero(searched), np.zeros(searched.sum()), SEARCH_M)
    tracks = []
    for k, i in enumerate(picked):
        mine = owner[at] == k
        if mine.sum() < MIN_SUPPORT:
            continue
        line = robust_line(ys[mine], ds[mine], MIN_SUPPORT, MAX_SPREAD_M)
        if line is None:
            continue
        keep = mine & (np.abs(ds - (line[0] + line[1] * ys)) < MAX_SPREAD_M)
        lo, hi = run_extent(ys[keep], ys[keep].min(), ys[keep].max(), MAX_GAP_M)
        tracks.append(_Track(i, slice(k * n, (k + 1) * n), ys[keep], ds[keep], lo, hi))
    _follow(ev, tracks, searched)
    out = list(lanes)
    for t in tracks:
        t.fit()
        out[t.index] = _moved(lanes[t.index], t, y[t.at], x[t.at], z[t.at])
    # A painted lane with no paint to lock onto, and one that followed the same paint as a
    # better-supported lane, are dropped (held-out sim: F1 50.0 -> 51.7, x near 0.61 -> 0.53 m)
    drop = (set(picked) - {t.index for t in tracks}) | _duplicates(tracks, out)
    return [ln for i, ln in enumerate(out) if i not in drop]


def _duplicates(tracks: list[_Track], lanes: list[DetectedLane]) -> set[int]:
    """Indices of the lanes whose followed run lies on the same paint as that of a lane with
    more ridges: the network's near-duplicates, which the second stage brings together."""
    order = sorted(tracks, key=lambda t: -len(t.ys))
    kept, drop = [], set()
    for t in order:
        pts = lanes[t.index].points
        for k in kept:
            other = lanes[k.index].points
            lo, hi = max(t.lo, k.lo), min(t.hi, k.hi)
            if hi - lo < DUPLICATE_OVERLAP_M:
                continue
            at = np.arange(lo, hi, STEP_M)
            gap = np.interp(at, pts[:, 1], pts[:, 0]) - np.interp(at, other[:, 1], other[:, 0])
            if np.median(np.abs(gap)) < DUPLICATE_M:
                drop.add(t.index)
                break
        else:
            kept.append(t)
    return drop


def _follow(ev: PaintEvidence, tracks: list[_Track], searched: np.ndarray) -> None:
    """Each round, every track still growing searches its samples not searched yet within
    ``AHEAD_M`` of its run, around its corrected lane, and takes the ridges that agree."""
    growing = list(tracks)
    for _ in range(ROUNDS):
        picks, moves = [], []
        for t in growing:
            t.fit()
            y = ev.y[t.at]
            new = ~searched[t.at] & (y >= t.lo - AHEAD_M) & (y <= t.hi + AHEAD_M)
            picks.append(t.at.start + np.flatnonzero(new))
            moves.append(extended(y[new], t.knots, t.values))
        pick = np.concatenate(picks) if picks else np.zeros(0, dtype=int)
        if len(pick) == 0:
            return
        searched[pick] = True
        at, ys, ds = ev.search(pick, np.concatenate(moves), TRACK_M)
        still = []
        for t in growing:
            mine = (at >= t.at.start) & (at < t.at.stop)
            agree = np.abs(ds[mine] - extended(ys[mine], t.knots, t.values)) < TRACK_M
            t.ys = np.concatenate([t.ys, ys[mine][agree]])
            t.ds = np.concatenate([t.ds, ds[mine][agree]])
            lo, hi = run_extent(t.ys, t.lo, t.hi, MAX_GAP_M)
            if lo < t.lo or hi > t.hi:
                t.lo, t.hi = lo, hi
                still.append(t)
        growing = still


def _moved(lane: DetectedLane, t: _Track, y, x, z) -> DetectedLane:
    """``lane`` corrected along its followed run, with the samples the run reaches below its
    first point and beyond its last added."""
    pts = lane.points
    near = y[(y >= min(pts[0, 1], max(t.lo, NEAR_M))) & (y < pts[0, 1])]
    far = y[(y > pts[-1, 1]) & (y <= t.hi)]

    def ext(at: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(at, y, x), at, np.interp(at, y, z)], 1)

    out = np.concatenate([ext(near), pts, ext(far)])
    out[:, 0] += np.interp(out[:, 1], t.knots, np.clip(t.values, -MAX_SHIFT_M, MAX_SHIFT_M))
    out[:, 2] = _flattened(out[:, 1], out[:, 2])
    return replace(lane, points=out)


def _flattened(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Heights ``z`` blended from the ego's ground plane (``FLAT_M[0]`` ahead) to themselves
    (``FLAT_M[1]``): near the car the road is where the wheels are, and the network's heights
    there are noisier than that."""
    return z * np.clip((y - FLAT_M[0]) / (FLAT_M[1] - FLAT_M[0]), 0.0, 1.0)
