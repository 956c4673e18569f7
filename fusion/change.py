"""Change in the road: a lane that was repainted away or closed stops being seen, while the
traversals that drive past it go on. Each fused lane counts the traversals that drove past it
after it was last seen, none of them seeing it; ``FusionConfig.retire_after`` of them retire
it (kept, no longer served). A new line needs nothing here: it is published once enough
traversals from enough devices see it, as every line is."""

from __future__ import annotations

from datetime import datetime

import numpy as np
from scipy.spatial import cKDTree

from fusion.types import FusionConfig, Traversal

#: A traversal drove past a lane where its path came near this share of the lane's points.
PASSING_SHARE = 0.6
SAMPLE_EVERY = 5  # of the lane's points (1 m apart)


def paths(traversals: list[Traversal]) -> dict[str, cKDTree]:
    """A search tree of each traversal's driven path (those with one)."""
    return {
        t.segment_id: cKDTree(np.asarray(t.path)[:, :2])
        for t in traversals
        if t.path is not None and len(t.path) >= 2
    }


def missed_since_seen(
    points: np.ndarray,
    seen_by: set[str],
    last_seen: datetime,
    traversals: list[Traversal],
    trees: dict[str, cKDTree],
    cfg: FusionConfig,
) -> int:
    """How many traversals after ``last_seen`` drove past the lane ``points`` without being
    among ``seen_by``."""
    probe = np.asarray(points)[::SAMPLE_EVERY, :2]
    missed = 0
    for t in traversals:
        tree = trees.get(t.segment_id)
        if tree is None or t.segment_id in seen_by or t.seen_at <= last_seen:
            continue
        dist, _ = tree.query(probe, distance_upper_bound=cfg.passing_m)
        missed += bool(np.isfinite(dist).mean() >= PASSING_SHARE)
    return missed
