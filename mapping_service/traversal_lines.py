"""One traversal's lines: its frames' lanes (each seen a few metres further on than the last)
chained into tracks of the same line and averaged along it. Within one traversal the frames
agree closely (they share the trajectory and its GPS bias), so this is where detections that
come and go become whole lines, before any other traversal is looked at."""

from __future__ import annotations

from collections import Counter

import numpy as np

from geometry.polyline import arc_length, resample_by_arc_length
from geometry.station_frame import StationFrame
from mapping_service.fusion_model import FrameLane, FusionConfig, Traversal, TraversalLine
from mapping_service.line_fusion import matches, station_mean

#: Detections far ahead are less sure: a point's weight falls to half at this distance (m)
#: along the lane from the detection's nearest point.
RANGE_HALF_WEIGHT_M = 30.0
#: A track's reference is re-averaged from its detections after every so many of them.
REFRESH_EVERY = 2


class _Track:
    def __init__(self, points: np.ndarray):
        self.reference = points
        self.frame = StationFrame(points)
        self.members: list[tuple[FrameLane, np.ndarray, np.ndarray]] = []

    def extend(self, points: np.ndarray) -> None:
        """Continues the reference with the points that lie beyond either of its ends."""
        s, _ = self.frame.project(points)
        before, after = points[s < -0.5], points[s > self.frame.length + 0.5]
        sb, sa = s[s < -0.5], s[s > self.frame.length + 0.5]
        if len(before) == 0 and len(after) == 0:
            return
        self.reference = np.concatenate(
            [before[np.argsort(sb)], self.reference, after[np.argsort(sa)]]
        )
        self.frame = StationFrame(self.reference)


def lane_points(lane: FrameLane, spacing: float, near_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A detection's points within ``near_m`` along it from its nearest one, resampled every
    ``spacing``, and each one's weight (its confidence, falling with the distance)."""
    pts = resample_by_arc_length(lane.points, spacing)
    along = arc_length(pts)
    pts, along = pts[along <= near_m], along[along <= near_m]
    return pts, lane.confidence / (1.0 + (along / RANGE_HALF_WEIGHT_M) ** 2)


def traversal_lines(trav: Traversal, cfg: FusionConfig) -> list[TraversalLine]:
    tracks: list[_Track] = []
    for lane in sorted(trav.lanes, key=lambda ln: ln.frame_index):
        if len(lane.points) < 2 or arc_length(lane.points)[-1] < cfg.station_m:
            continue
        pts, w = lane_points(lane, cfg.station_m, cfg.near_range_m)
        if len(pts) < 2:
            continue
        best, best_lateral = None, np.inf
        for track in tracks:
            o = matches(
                track.frame, pts, cfg.traversal_match_m, cfg.match_heading_deg, cfg.match_overlap_m
            )
            if o is not None and o.lateral_m < best_lateral:
                best, best_lateral = track, o.lateral_m
        if best is None:
            best = _Track(pts)
            tracks.append(best)
        else:
            best.extend(pts)
        best.members.append((lane, pts, w * trav.weight))
        if len(best.members) % REFRESH_EVERY == 0:
            _refresh(best, cfg)
    lines = []
    for track in tracks:
        if len(track.members) < cfg.min_detections:
            continue
        for mean in _average(track, cfg):
            lines.append(_line(trav.segment_id, track, mean))
    return lines


def _average(track: _Track, cfg: FusionConfig):
    members = [(pts, w) for _, pts, w in track.members]
    return station_mean(track.frame, members, cfg.station_m, 2 * cfg.huber_m, cfg.max_gap_m)


def _refresh(track: _Track, cfg: FusionConfig) -> None:
    pieces = _average(track, cfg)
    if pieces:
        track.reference = max(pieces, key=lambda m: len(m.points)).points
        track.frame = StationFrame(track.reference)


def _line(segment_id: str, track: _Track, mean) -> TraversalLine:
    votes: Counter = Counter()
    for lane, _, w in track.members:
        votes[lane.category] += float(w.sum())
    category = min(votes, key=lambda c: (-votes[c], c))
    conf = float(np.mean([lane.confidence for lane, _, _ in track.members]))
    return TraversalLine(segment_id, mean.points, mean.support, category, conf, len(track.members))
