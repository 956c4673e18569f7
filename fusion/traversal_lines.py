"""One traversal's lines, from the lanes its frames detected. Each detection alone is noisy
(the shipped tiny detector: 0.74 m of lateral scatter, nearly independent from frame to frame,
by ``benchmarks/map_quality_diagnosis.py``), so lines are found where many detections agree:
every detection point is placed along the
vehicle's own path, as ``(s, d)``, the lateral spread of the points is summed in short windows
along the path (a kernel density), its peaks are the lines there, and peaks in successive
windows are linked into tracks. Each track is then the robust mean of the points that lie
near it. Lines closer than two noise widths cannot be told apart this way (a kerb and the
edge line two metres inside it come out as one)."""

from __future__ import annotations

from collections import Counter

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from fusion.line_match import station_mean
from fusion.types import FrameLane, FusionConfig, Traversal, TraversalLine
from geometry.polyline import arc_length, resample_by_arc_length
from geometry.station_frame import StationFrame

#: Detections far ahead are less sure: a point's weight falls to half at this distance (m)
#: along the lane from the detection's nearest point.
RANGE_HALF_WEIGHT_M = 30.0
#: The windows along the path (m): their length and the step between them.
WINDOW_M, STEP_M = 15.0, 5.0
#: The lateral grid (m) the density is summed on, its reach either side and its bandwidth.
#: These and the peak limits were chosen on benchmarks/map_quality.py's recordings, by the
#: error of each traversal's lines against the true ones once shifted onto them (a wider
#: bandwidth and fewer, further apart peaks than first tried: 0.5 m, 30 %, 1.5 m).
GRID_M, REACH_M, BANDWIDTH_M = 0.1, 15.0, 0.5
#: A peak needs this share of the window's highest and this lateral distance to the next.
PEAK_SHARE, PEAK_SEPARATION_M = 0.3, 1.5
#: A peak continues a track when within this of the track's last (m).
LINK_M = 0.8
#: The path is smoothed over this many metres before lines are placed along it.
PATH_SMOOTH_M = 3.0


def lane_points(lane: FrameLane, spacing: float, near_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A detection's points within ``near_m`` along it from its nearest one, resampled every
    ``spacing``, and each one's weight (its confidence, falling with the distance)."""
    pts = resample_by_arc_length(lane.points, spacing)
    along = arc_length(pts)
    pts, along = pts[along <= near_m], along[along <= near_m]
    return pts, lane.confidence / (1.0 + (along / RANGE_HALF_WEIGHT_M) ** 2)


def path_frame(path: np.ndarray) -> StationFrame:
    dense = resample_by_arc_length(path[:, :2], 1.0)
    if len(dense) > 3:
        dense = gaussian_filter1d(dense, PATH_SMOOTH_M, axis=0, mode="nearest")
    return StationFrame(dense)


def _peaks(d: np.ndarray, w: np.ndarray) -> np.ndarray:
    grid = np.arange(-REACH_M, REACH_M + GRID_M / 2, GRID_M)
    hist = np.bincount(np.clip(((d + REACH_M) / GRID_M).round().astype(int), 0, len(grid) - 1),
                       w, len(grid))  # fmt: skip
    density = gaussian_filter1d(hist, BANDWIDTH_M / GRID_M, mode="constant")
    if density.max() <= 0:
        return np.zeros(0)
    k, _ = find_peaks(density, height=PEAK_SHARE * density.max(),
                      distance=max(1, round(PEAK_SEPARATION_M / GRID_M)))  # fmt: skip
    return grid[k]


def _tracks(s: np.ndarray, d: np.ndarray, w: np.ndarray) -> list[np.ndarray]:
    """The lines as ``(k, 2)`` arrays of (window centre, peak offset)."""
    tracks: list[list[tuple[float, float]]] = []
    live: list[int] = []  # tracks that had a peak in the previous window
    for c in np.arange(s.min() + WINDOW_M / 2, s.max() - WINDOW_M / 2 + STEP_M, STEP_M):
        sel = np.abs(s - c) <= WINDOW_M / 2
        peaks = _peaks(d[sel], w[sel]) if sel.sum() >= 3 else np.zeros(0)
        pairs = sorted((abs(p - tracks[t][-1][1]), i, t) for i, p in enumerate(peaks) for t in live)
        used_p, used_t, now = set(), set(), []
        for gap, i, t in pairs:
            if gap <= LINK_M and i not in used_p and t not in used_t:
                tracks[t].append((c, peaks[i]))
                used_p.add(i), used_t.add(t), now.append(t)
        for i, p in enumerate(peaks):
            if i not in used_p:
                tracks.append([(c, p)])
                now.append(len(tracks) - 1)
        live = now
    return [np.array(t) for t in tracks if len(t) >= 3]


def _offset_at(track: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The track's offset at stations ``s``: held half a window past its ends, nan beyond."""
    out = np.interp(s, track[:, 0], track[:, 1])
    out[(s < track[0, 0] - WINDOW_M / 2) | (s > track[-1, 0] + WINDOW_M / 2)] = np.nan
    return out


def traversal_lines(trav: Traversal, cfg: FusionConfig) -> list[TraversalLine]:
    if trav.path is None or len(trav.path) < 2 or arc_length(trav.path[:, :2])[-1] < WINDOW_M:
        return []
    frame = path_frame(trav.path)
    pts, w, det = [], [], []
    for k, lane in enumerate(trav.lanes):
        if len(lane.points) >= 2 and arc_length(lane.points)[-1] >= cfg.station_m:
            p, pw = lane_points(lane, cfg.station_m, cfg.near_range_m)
            pts.append(p), w.append(pw * trav.weight), det.append(np.full(len(p), k))
    if not pts:
        return []
    pts, w, det = np.concatenate(pts), np.concatenate(w), np.concatenate(det)
    s, d = frame.project(pts)
    inside = np.abs(d) <= REACH_M
    pts, w, det, s, d = pts[inside], w[inside], det[inside], s[inside], d[inside]
    if len(s) < 3:
        return []
    tracks = _tracks(s, d, w)
    if not tracks:
        return []
    # Each point goes to the nearest track at its station, if near enough.
    at = np.stack([_offset_at(t, s) for t in tracks])
    gap = np.abs(at - d)
    gap[~np.isfinite(gap)] = np.inf
    nearest = gap.argmin(0)
    near = gap[nearest, np.arange(len(s))] <= cfg.traversal_match_m
    lines = []
    for k, t in enumerate(tracks):
        mine = near & (nearest == k)
        if len(np.unique(det[mine])) < cfg.min_detections:
            continue
        ref = StationFrame(np.column_stack([frame.point(t[:, 0], t[:, 1])]))
        means = station_mean(ref, [(pts[mine], w[mine])], cfg.station_m, 2 * cfg.huber_m,
                             cfg.max_gap_m)  # fmt: skip
        lanes = [trav.lanes[i] for i in np.unique(det[mine])]
        for mean in means:
            lines.append(_line(trav.segment_id, lanes, mean))
    return lines


def _line(segment_id: str, lanes: list[FrameLane], mean) -> TraversalLine:
    votes = Counter()
    for lane in lanes:
        votes[lane.category] += lane.confidence
    category = min(votes, key=lambda c: (-votes[c], c))
    conf = float(np.mean([lane.confidence for lane in lanes]))
    return TraversalLine(segment_id, mean.points, mean.support, category, conf, len(lanes))
