"""Which lane of a map fused afresh is which lane of the map before: a lane keeps its identity
while it moves a little (a new traversal refines it, a receiver's offset is re-estimated),
so that readers paging the map, and anyone who stored a lane's id, see the same lane."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from geometry.polyline import bounding_box, boxes_near, resample_by_arc_length

#: A new lane continues an old one where at least this share of the shorter one's length
#: lies within ``NEAR_M`` of the other.
MIN_SHARED = 0.5
NEAR_M = 1.0
SAMPLE_M = 1.0
TREE_M = 0.2


def _shared(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The share of the shorter line's samples within ``NEAR_M`` of the other, and their
    median distance."""
    pa, pb = resample_by_arc_length(a[:, :2], SAMPLE_M), resample_by_arc_length(b[:, :2], SAMPLE_M)
    short, other = (pa, pb) if len(pa) <= len(pb) else (pb, pa)
    if len(short) < 2 or len(other) < 2:
        return 0.0, np.inf
    # To the other line's points every TREE_M: within TREE_M / 2 of the distance to the line.
    d, _ = cKDTree(resample_by_arc_length(other, TREE_M)).query(short)
    near = d <= NEAR_M
    return float(near.mean()), float(np.median(d[near])) if near.any() else np.inf


def successors(old: list[np.ndarray], new: list[np.ndarray]) -> list[int | None]:
    """For each new lane (ENU points), the index of the old lane it continues, or None; each
    old lane is continued by one new lane at most (the pairs sharing most road first)."""
    if not old or not new:
        return [None] * len(new)
    boxes_old = np.array([bounding_box(o) for o in old])
    candidates = []
    for j, n in enumerate(new):
        for i in boxes_near(bounding_box(n), boxes_old, NEAR_M):
            share, dist = _shared(old[i], n)
            if share >= MIN_SHARED:
                candidates.append((-share, dist, int(i), j))
    out: list[int | None] = [None] * len(new)
    taken: set[int] = set()
    for _, _, i, j in sorted(candidates):
        if out[j] is None and i not in taken:
            out[j] = i
            taken.add(i)
    return out
