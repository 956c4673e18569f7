"""A synthetic street for fusion tests: parallel lane lines along a gently curving road, and
traversals that see them frame by frame, each shifted by its own known offset (a GPS bias)
and with small noise on every point."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np

from fusion.types import FrameLane, Traversal

#: Lateral positions (m) of the street's lines from its centre, and their categories.
LINES = ((-8.4, 21), (-6.3, 2), (-3.1, 1), (0.0, 10), (3.1, 1), (6.3, 2), (8.4, 20))
START = datetime(2026, 6, 1, 8, 0, tzinfo=UTC)


def centre(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(N, 2)`` and unit normals (left) of the road's centre at stations ``s``."""
    heading = 0.3 + 0.6 * np.sin(s / 120.0)
    ds = np.gradient(s)
    xy = np.stack([np.cumsum(np.cos(heading) * ds), np.cumsum(np.sin(heading) * ds)], 1)
    return xy, np.stack([-np.sin(heading), np.cos(heading)], 1)


def true_line(offset: float, s0: float = 0.0, s1: float = 400.0) -> np.ndarray:
    s = np.arange(0.0, 400.0, 0.5)
    xy, n = centre(s)
    keep = (s >= s0) & (s <= s1)
    return (xy + offset * n)[keep]


def traversal(
    segment_id: str,
    offset_en: tuple[float, float],
    rng: np.random.Generator,
    *,
    device: str = "cam-a",
    contributor: int = 1,
    s_range: tuple[float, float] = (20.0, 330.0),
    noise_m: float = 0.05,
    lines=LINES,
    wander=None,
) -> Traversal:
    """Frames every 5 m over ``s_range`` of a car in the lane right of the centre, each seeing
    every line from 4 m to 40 m ahead. ``wander(s) -> (n, 2)``: a bias that changes along
    the road (a receiver's as it drives), added to the offset of what each frame at station
    ``s`` saw and of the path there."""
    extra = wander if wander is not None else (lambda s: np.zeros((len(s), 2)))
    s_all = np.arange(0.0, 400.0, 0.5)
    xy, n = centre(s_all)
    driven = (s_all >= s_range[0]) & (s_all <= s_range[1])
    path = xy[driven] - 1.6 * n[driven] + np.asarray(offset_en) + extra(s_all[driven])
    path = np.column_stack([path, np.zeros(len(path))])
    lanes = []
    for k, s_car in enumerate(np.arange(s_range[0], s_range[1], 5.0)):
        seen = (s_all >= s_car + 4.0) & (s_all <= s_car + 40.0)
        for t, cat in lines:
            pts = xy[seen][::4] + t * n[seen][::4] + np.asarray(offset_en)
            pts = pts + extra(np.array([s_car]))  # the receiver's error when the frame was seen
            pts = pts + rng.normal(0.0, noise_m, pts.shape)
            pts3 = np.column_stack([pts, np.full(len(pts), 1.0)])
            lanes.append(FrameLane(pts3, cat, 0.9, k))
    return Traversal(segment_id, contributor, device, START + timedelta(hours=len(segment_id)),
                     1.0, tuple(lanes), path)  # fmt: skip


def biased_fleet(n: int, seed: int = 0, bias_m: float = 1.5) -> tuple[list[Traversal], np.ndarray]:
    """``n`` traversals by ``min(n, 4)`` devices with offsets of about ``bias_m`` whose mean
    is exactly zero (the map's gauge), and those offsets."""
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0.0, bias_m, (n, 2))
    offsets -= offsets.mean(0)
    fleet = [
        traversal(f"seg-{i:02d}", tuple(offsets[i]), rng, device=f"cam-{i % 4}", contributor=i % 3)
        for i in range(n)
    ]
    return fleet, offsets
