"""Each traversal's own offset against the map: a GPS receiver's bias moves everything one
traversal saw by about the same metres, so it is estimated from all of its lines at once and
removed before they are averaged with others. A coarse search over shifts (robust to the
half of the lines another lane's markings would also fit) is followed by point-to-line least
squares on the points that lie near the map; a Gaussian prior keeps shifts small where the
lines leave one direction free (a straight road says nothing about along-road offsets).

Where the fused map then sits: with no surveyed reference, the fleet's average is the best
estimate of where the road is, and it should be so locally: ``local_gauge`` takes from each
traversal's offset the weighted mean offset of the traversals around it, so that the offsets
(not the map) carry the GPS errors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fusion.types import FusionConfig
from geometry.polyline import resample_by_arc_length

#: Spacing (m) of the map's points the traversal's points are compared with.
MAP_SPACING = 0.5
REFINE_STEPS = 6
#: The coarse search looks at every so many points only (the refinement at all of them); it
#: scores every shift at every ``SPARSE``-th of those first, then the ``SHORTLIST`` best.
SEARCH_EVERY = 4
SPARSE = 4
SHORTLIST = 6
#: The sparse sample is used where it holds this many points at least.
MIN_SPARSE = 50
PRIOR_SHARE = 0.1


@dataclass(frozen=True)
class MapPoints:
    """The map's lines as dense points with the unit normal of their line at each."""

    points: np.ndarray  # (N, 2)
    normals: np.ndarray  # (N, 2)
    tree: cKDTree

    @classmethod
    def of(cls, lines: list[np.ndarray]) -> MapPoints | None:
        pts, normals = [], []
        for line in lines:
            dense = resample_by_arc_length(line[:, :2], MAP_SPACING)
            if len(dense) < 2:
                continue
            ahead = np.gradient(dense, axis=0)
            ahead /= np.maximum(np.linalg.norm(ahead, axis=1, keepdims=True), 1e-12)
            pts.append(dense)
            normals.append(np.stack([-ahead[:, 1], ahead[:, 0]], axis=1))
        if not pts:
            return None
        p = np.concatenate(pts)
        return cls(p, np.concatenate(normals), cKDTree(p))


def search_offset(
    points: np.ndarray, weights: np.ndarray, ref: MapPoints, cfg: FusionConfig
) -> np.ndarray:
    """The shift ``(2,)`` on a grid of ``offset_step_m`` within ``offset_search_m`` that best
    lays the points on the map (truncated squares plus the prior), then refined. Every shift
    of the grid is scored on a sparse sample of the points, the ``SHORTLIST`` best again on
    a denser one (a shortlist: the best of the grid on the denser sample is found where the
    sparse sample ranks it among the best; short pieces are scored on the denser one only)."""
    steps = np.arange(-cfg.offset_search_m, cfg.offset_search_m + 1e-9, cfg.offset_step_m)
    grid = np.array([(dx, dy) for dx in steps for dy in steps])
    grid = grid[(grid**2).sum(1) <= cfg.offset_search_m**2]
    # The prior costs a shift of offset_prior_m what PRIOR_SHARE of the points lying off the
    # map would: weak enough that the lines decide whenever they see a pattern.
    prior = PRIOR_SHARE * cfg.offset_inlier_m**2 / cfg.offset_prior_m**2

    def costs(every: int, shifts: np.ndarray) -> np.ndarray:
        pts, w = points[::every], weights[::every]
        moved = pts[None, :, :] + shifts[:, None, :]
        dist, _ = ref.tree.query(moved.reshape(-1, 2), distance_upper_bound=2.0)
        dist = np.minimum(dist.reshape(len(shifts), len(pts)), cfg.offset_inlier_m)
        return (w * dist**2).sum(1) + prior * w.sum() * (shifts**2).sum(1)

    if len(points) < MIN_SPARSE * SEARCH_EVERY * SPARSE:  # a short piece: all on the denser
        best = grid[int(np.argmin(costs(SEARCH_EVERY, grid)))]
    else:
        short = grid[np.argsort(costs(SEARCH_EVERY * SPARSE, grid), kind="stable")[:SHORTLIST]]
        best = short[int(np.argmin(costs(SEARCH_EVERY, short)))]
    return refine_offset(points, weights, ref, cfg, best)


def refine_offset(
    points: np.ndarray,
    weights: np.ndarray,
    ref: MapPoints,
    cfg: FusionConfig,
    start: np.ndarray,
) -> np.ndarray:
    """Point-to-line least squares for the shift, from ``start``, over the points within
    ``offset_inlier_m`` of the map, with the prior towards no shift."""
    o = np.asarray(start, dtype=float).copy()
    lam = 1.0 / cfg.offset_prior_m**2
    for _ in range(REFINE_STEPS):
        dist, k = ref.tree.query(points + o, distance_upper_bound=cfg.offset_inlier_m)
        near = np.isfinite(dist)
        if near.sum() < 3:
            return o
        n = ref.normals[k[near]]
        r = ((points[near] + o - ref.points[k[near]]) * n).sum(1)
        w = weights[near] / max(weights[near].mean(), 1e-12)
        A = (n * w[:, None]).T @ n + lam * np.eye(2) * 1e-2 * near.sum()
        b = -(n * (w * r)[:, None]).sum(0) - lam * 1e-2 * near.sum() * o
        o = o + np.linalg.solve(A, b)
    return o


#: The reach (m, a Gaussian's sigma) of the local average the offsets are centred on.
GAUGE_RADIUS_M = 60.0
#: Huber scale (m) of that average: a receiver placed far off (a wrong match, an outlying
#: fix) does not move the map, while the biases of ordinary receivers (metres) average out.
GAUGE_HUBER_M = 3.0
GAUGE_STEPS = 4


def local_gauge(offsets: dict, centres: dict, weights: dict) -> dict:
    """The offsets less the robust (Huber) Gaussian-weighted mean offset of those around each
    (by the distance between their centres); keys are any sortable ids."""
    ids = sorted(weights)
    if not ids:
        return offsets
    c = np.array([centres[k] for k in ids])
    o = np.array([offsets[k] for k in ids])
    w = np.array([weights[k] for k in ids])
    d2 = ((c[:, None, :] - c[None, :, :]) ** 2).sum(-1)
    kernel = np.exp(-d2 / (2 * GAUGE_RADIUS_M**2)) * w[None, :]
    mean = kernel @ o / np.maximum(kernel.sum(1, keepdims=True), 1e-12)
    for _ in range(GAUGE_STEPS):
        far = np.linalg.norm(o[None, :, :] - mean[:, None, :], axis=2)
        k = kernel * np.minimum(1.0, GAUGE_HUBER_M / np.maximum(far, 1e-12))
        mean = k @ o / np.maximum(k.sum(1, keepdims=True), 1e-12)
    out = dict(offsets)
    for i, k in enumerate(ids):
        out[k] = o[i] - mean[i]
    return out
