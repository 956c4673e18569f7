"""Where each traversal sits relative to the others, before any map exists: every pair of
traversals that drove the same road is registered to each other (``offsets.search_offset``
of one's lines onto the other's), and the shifts of all traversals are then solved for at
once from those relative shifts, robustly (a pair that locked onto the neighbouring lane's
lines disagrees with the loops through the other traversals and is discounted), with the
GPS as a weak prior towards no shift. Unlike registering each traversal to the map built so
far, the answer does not depend on which traversal came first, and one traversal's wrong
match cannot become the map the others are laid on."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from fusion.offsets import MapPoints, search_offset
from fusion.types import FusionConfig, TraversalLine
from geometry.polyline import bounding_box, boxes_near

#: Each traversal is registered to at most this many others (those it shares most road with).
NEIGHBOURS = 8
#: A pair shares road where this share of the smaller one's points lie within
#: ``offset_search_m`` of the other's.
MIN_SHARED = 0.3
#: Scale (m) of the robust loss on a pair's disagreement with the solution.
PAIR_SCALE_M = 0.3


def _points(lines: list[TraversalLine], cap: float) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([ln.points[:, :2] for ln in lines])
    return pts, np.concatenate([np.minimum(ln.support, cap) for ln in lines])


def relative_offsets(
    ids: list[str], lines: dict[str, list[TraversalLine]], cfg: FusionConfig, cap: float
) -> list[tuple[int, int, np.ndarray, float]]:
    """``(i, j, shift, weight)``: laying traversal ``i``'s lines on ``j``'s takes ``shift``;
    ``weight`` is the share of ``i``'s points that then lie on ``j``'s lines."""
    own = [_points(lines[k], cap) if lines.get(k) else None for k in ids]
    maps = [MapPoints.of([ln.points for ln in lines[k]]) if lines.get(k) else None for k in ids]
    present = [i for i, p in enumerate(own) if p is not None and maps[i] is not None]
    if len(present) < 2:
        return []
    boxes = np.array([bounding_box(own[i][0]) for i in present])
    pairs, done = [], set()
    for a, i in enumerate(present):
        near = [present[b] for b in boxes_near(boxes[a], boxes, cfg.offset_search_m) if b != a]
        shared = []
        for j in near:
            dist, _ = maps[j].tree.query(own[i][0][::4], distance_upper_bound=cfg.offset_search_m)
            shared.append((float(np.isfinite(dist).mean()), j))
        for share, j in sorted(shared, reverse=True)[:NEIGHBOURS]:
            if share < MIN_SHARED or (j, i) in done:
                continue
            done.add((i, j))
            shift = search_offset(*own[i], maps[j], cfg)
            dist, _ = maps[j].tree.query(
                own[i][0] + shift, distance_upper_bound=cfg.offset_inlier_m
            )
            pairs.append((i, j, shift, float(np.isfinite(dist).mean())))
    return pairs


def solve_offsets(
    n: int, pairs: list[tuple[int, int, np.ndarray, float]], cfg: FusionConfig
) -> np.ndarray:
    """``(n, 2)`` the shifts with ``x_i - x_j`` nearest each pair's shift (soft L1 at
    ``PAIR_SCALE_M``, each pair weighed by its inlier share), their mean held at zero
    and each drawn weakly towards no shift (``offset_prior_m``)."""
    if not pairs:
        return np.zeros((n, 2))
    i = np.array([p[0] for p in pairs])
    j = np.array([p[1] for p in pairs])
    r = np.array([p[2] for p in pairs])
    w = np.sqrt(np.array([p[3] for p in pairs]))[:, None]
    prior = PAIR_SCALE_M / cfg.offset_prior_m

    def residuals(x: np.ndarray) -> np.ndarray:
        xy = x.reshape(n, 2)
        pair = (w * (xy[i] - xy[j] - r)).reshape(-1)
        return np.concatenate([pair, prior * xy.reshape(-1), 10.0 * xy.mean(0)])

    fit = least_squares(residuals, np.zeros(2 * n), loss="soft_l1", f_scale=PAIR_SCALE_M)
    return fit.x.reshape(n, 2)
