"""Polylines: resampling by y (with visibility) and by arc length, distances between them,
their bounding boxes, their pieces outside circles and inside boxes. (Station coordinates
along a line are ``geometry.station_frame``.)

A polyline is an ``(N, D)`` array of points, D = 2 or 3, in order along the line.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ResampledLane:
    """A lane sampled at fixed forward distances ``y`` (ego frame, metres)."""

    y: np.ndarray  # (M,)
    x: np.ndarray  # (M,) lateral position, extrapolated outside the lane's own y range
    z: np.ndarray  # (M,) height, extrapolated likewise
    visible: np.ndarray  # (M,) bool: y lies within the lane's y range (widened by the margin)


def resample_at_y(points: np.ndarray, y_samples: np.ndarray, margin: float = 0.0) -> ResampledLane:
    """Sample a lane's x and z at the forward distances ``y_samples``.

    Points are sorted by y first and duplicate y values dropped; x and z are linearly
    interpolated and linearly extrapolated beyond the ends, as the OpenLane tools do. A sample is
    visible when ``min_y - margin <= y <= max_y + margin``.
    """
    pts = np.asarray(points, dtype=float)
    ys = np.asarray(y_samples, dtype=float)
    order = np.argsort(pts[:, 1], kind="stable")
    pts = pts[order]
    _, first = np.unique(pts[:, 1], return_index=True)
    pts = pts[first]
    if len(pts) < 2:
        raise ValueError("a lane needs at least two points with distinct y to be resampled")
    x = _interp_extrapolate(ys, pts[:, 1], pts[:, 0])
    z = _interp_extrapolate(ys, pts[:, 1], pts[:, 2])
    visible = (ys >= pts[0, 1] - margin) & (ys <= pts[-1, 1] + margin)
    return ResampledLane(y=ys, x=x, z=z, visible=visible)


def _interp_extrapolate(xq: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    out = np.interp(xq, xp, fp)
    lo, hi = xq < xp[0], xq > xp[-1]
    out[lo] = fp[0] + (xq[lo] - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
    out[hi] = fp[-1] + (xq[hi] - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return out


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length ``(N,)`` along the polyline, starting at 0."""
    pts = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample_by_arc_length(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along the polyline, always keeping both end points."""
    if spacing <= 0:
        raise ValueError("spacing must be positive")
    pts = np.asarray(points, dtype=float)
    s = arc_length(pts)
    s_new = np.arange(0.0, s[-1], spacing)
    if s[-1] - s_new[-1] > 1e-9 * max(1.0, s[-1]):
        s_new = np.append(s_new, s[-1])
    return np.stack([np.interp(s_new, s, pts[:, d]) for d in range(pts.shape[1])], axis=1)


def _nearest_on_segments(points: np.ndarray, polyline: np.ndarray):
    """For each point: the index of the polyline's nearest segment, the fraction along it and
    the distance to it."""
    p = np.asarray(points, dtype=float)[:, None, :]
    line = np.asarray(polyline, dtype=float)
    a, b = line[:-1][None], line[1:][None]
    ab = b - a
    denom = np.maximum((ab * ab).sum(-1), 1e-18)
    t = np.clip(((p - a) * ab).sum(-1) / denom, 0.0, 1.0)
    dist = np.sqrt(((p - (a + t[..., None] * ab)) ** 2).sum(-1))
    k = dist.argmin(axis=1)
    rows = np.arange(len(k))
    return k, t[rows, k], dist[rows, k]


def point_to_polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance ``(N,)`` from each point to the nearest point on the polyline's segments."""
    return _nearest_on_segments(points, polyline)[2]


def bounding_box(points: np.ndarray) -> np.ndarray:
    """``(4,)`` min x, min y, max x, max y of the points' first two coordinates."""
    pts = np.asarray(points, dtype=float)[:, :2]
    return np.concatenate([pts.min(0), pts.max(0)])


def boxes_near(box: np.ndarray, boxes: np.ndarray, margin: float) -> np.ndarray:
    """The indices of ``boxes`` ``(N, 4)`` that come within ``margin`` of ``box``."""
    b = np.asarray(boxes, dtype=float).reshape(-1, 4)
    ok = (b[:, 0] <= box[2] + margin) & (b[:, 2] >= box[0] - margin)
    ok &= (b[:, 1] <= box[3] + margin) & (b[:, 3] >= box[1] - margin)
    return np.flatnonzero(ok)


def chamfer_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric chamfer distance: the mean of the two mean point-to-polyline distances."""
    return 0.5 * float(
        point_to_polyline_distance(a, b).mean() + point_to_polyline_distance(b, a).mean()
    )


def hausdorff_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance between two polylines (vertex-to-segment)."""
    return float(
        max(point_to_polyline_distance(a, b).max(), point_to_polyline_distance(b, a).max())
    )


def _leaving_circle(a: np.ndarray, b: np.ndarray, centre: np.ndarray, r: float) -> np.ndarray:
    """The parameters t in [0, 1] where the segment a→b (x, y) crosses the circle."""
    d, f = b - a, a - centre
    qa, qb, qc = d @ d, 2 * f @ d, f @ f - r * r
    disc = qb * qb - 4 * qa * qc
    if qa == 0 or disc <= 0:
        return np.empty(0)
    t = (-qb + np.array([-1.0, 1.0]) * np.sqrt(disc)) / (2 * qa)
    return t[(t > 0) & (t < 1)]


def pieces_outside_circles(
    points: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> list[np.ndarray]:
    """The parts of a polyline ``(n, D)`` (D ≥ 2, x, y first) outside every circle
    ``centres (k, 2)``, ``radii (k,)``: cut where it crosses a circle's edge (the crossing
    point, interpolated in every coordinate, ends the piece), each piece of two points or more."""
    points = np.asarray(points, dtype=float)
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if len(centres) == 0:
        return [points]
    # Every vertex and every crossing, in order along the line.
    dense = [points[0]]
    for a, b in itertools.pairwise(points):
        cuts = [_leaving_circle(a[:2], b[:2], c, r) for c, r in zip(centres, radii)]
        ts = np.concatenate(cuts)
        dense += [a + t * (b - a) for t in np.sort(ts)] + [b]
    dense = np.asarray(dense)
    # A stretch between consecutive points is outside where its midpoint is.
    mids = (dense[:-1, :2] + dense[1:, :2]) / 2
    dist = np.linalg.norm(mids[:, None, :] - centres[None], axis=2)
    return _kept_runs(dense, np.all(dist > radii[None], axis=1))


def _kept_runs(dense: np.ndarray, kept: np.ndarray) -> list[np.ndarray]:
    """The pieces of ``dense`` over each run of kept stretches (``kept[i]``: the stretch from
    point i to i + 1)."""
    pieces, start = [], None
    for i, ok in enumerate(np.append(kept, False)):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            pieces.append(dense[start : i + 1])
            start = None
    return pieces


def pieces_inside_box(points: np.ndarray, box) -> list[np.ndarray]:
    """The parts of a polyline ``(n, D)`` (D ≥ 2, x, y first) inside the closed box ``(min x,
    min y, max x, max y)``: cut where it crosses the box's edge (the crossing point,
    interpolated in every coordinate, ends the piece), each piece of two points or more. Two
    boxes that share an edge cut a line crossing it at the same point."""
    p = np.asarray(points, dtype=float)
    x0, y0, x1, y1 = (float(v) for v in box)

    def inside(q: np.ndarray) -> np.ndarray:
        return (q[:, 0] >= x0) & (q[:, 0] <= x1) & (q[:, 1] >= y0) & (q[:, 1] <= y1)

    if len(p) < 2:
        return []
    if inside(p).all():
        return [p]
    a, d = p[:-1], np.diff(p, axis=0)
    where, at = [], []
    for k, edge in ((0, x0), (0, x1), (1, y0), (1, y1)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (edge - a[:, k]) / d[:, k]
        ok = (t > 0) & (t < 1)
        where.append(np.flatnonzero(ok))
        at.append(t[ok])
    seg, t = np.concatenate(where), np.concatenate(at)
    # Every vertex and every crossing, in order along the line.
    keys = np.concatenate([np.arange(len(p), dtype=float), seg + t])
    dense = np.concatenate([p, a[seg] + t[:, None] * d[seg]])[np.argsort(keys, kind="stable")]
    # A stretch between consecutive points is inside where its midpoint is.
    return _kept_runs(dense, inside((dense[:-1] + dense[1:]) / 2))
