"""Scores of a lane map against the world's true lines, over one stretch of road (ENU metres):

- Chamfer-distance AP at 0.5 / 1.0 / 1.5 m, MapTR style: the stretch is cut into 30 m
  patches along the road, every line clipped to each patch is one instance (pieces shorter
  than 5 m are dropped on both sides), predictions are ranked by confidence and each matches
  the nearest unmatched true instance of its patch within the threshold; AP is the area
  under the precision-recall curve (all points). One class: lane lines of any category.
- lateral error: each map point's (every 0.5 m) distance to the nearest true line, p50/p90;
- completeness (recall) and correctness (precision) within 0.2 / 0.5 / 1.0 m: the share of
  true (map) length that lies within the distance of a map (true) line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.polyline import chamfer_distance, point_to_polyline_distance, resample_by_arc_length
from geometry.station_frame import StationFrame

PATCH_M = 30.0
MIN_PIECE_M = 5.0
SAMPLE_M = 0.5
AP_THRESHOLDS = (0.5, 1.0, 1.5)
BUFFERS = (0.2, 0.5, 1.0)


@dataclass(frozen=True)
class Stretch:
    """The scored road: stations ``[s0, s1]`` along ``centre`` (ENU), within ``half_width``."""

    centre: np.ndarray
    s0: float
    s1: float
    half_width: float = 15.0


def _pieces(lines, stretch: Stretch, frame: StationFrame, lo: float, hi: float):
    out = []
    for ln in lines:
        pts = resample_by_arc_length(ln[:, :2], SAMPLE_M)
        s, d = frame.project(pts)
        inside = (s >= lo) & (s < hi) & (np.abs(d) <= stretch.half_width)
        idx = np.flatnonzero(inside)
        for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            if len(run) * SAMPLE_M >= MIN_PIECE_M:
                out.append(pts[run])
    return out


def average_precision(truth, pred, conf, stretch: Stretch, threshold: float) -> float:
    frame = StationFrame(stretch.centre)
    scored, n_true = [], 0
    for lo in np.arange(stretch.s0, stretch.s1, PATCH_M):
        hi = min(lo + PATCH_M, stretch.s1)
        gt = _pieces(truth, stretch, frame, lo, hi)
        n_true += len(gt)
        used = [False] * len(gt)
        ranked = sorted(zip(conf, pred), key=lambda cp: -cp[0])
        for c, line in ranked:
            for piece in _pieces([line], stretch, frame, lo, hi):
                dists = [chamfer_distance(piece, g) if not u else np.inf for g, u in zip(gt, used)]
                k = int(np.argmin(dists)) if dists else -1
                hit = k >= 0 and dists[k] < threshold
                if hit:
                    used[k] = True
                scored.append((c, hit))
    if n_true == 0:
        return float("nan")
    if not scored:
        return 0.0
    scored.sort(key=lambda x: -x[0])
    hits = np.array([h for _, h in scored], dtype=float)
    tp = np.cumsum(hits)
    precision = tp / np.arange(1, len(hits) + 1)
    recall = tp / n_true
    # All-point interpolation: precision made non-increasing, summed over recall steps.
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    steps = np.diff(np.concatenate([[0.0], recall]))
    return float((precision * steps).sum())


def _samples(lines, stretch: Stretch) -> np.ndarray:
    frame = StationFrame(stretch.centre)
    pieces = _pieces(lines, stretch, frame, stretch.s0, stretch.s1)
    return np.concatenate(pieces) if pieces else np.zeros((0, 2))


def _nearest(points: np.ndarray, lines) -> np.ndarray:
    if len(points) == 0 or not lines:
        return np.full(len(points), np.inf)
    return np.min([point_to_polyline_distance(points, ln[:, :2]) for ln in lines], axis=0)


def score(truth: list[np.ndarray], pred: list[np.ndarray], conf, stretch: Stretch) -> dict:
    """All the scores of map lines ``pred`` (with confidences ``conf``) against ``truth``."""
    out = {f"ap_{str(t).replace('.', '_')}": 0.0 for t in AP_THRESHOLDS}
    for t in AP_THRESHOLDS:
        out[f"ap_{str(t).replace('.', '_')}"] = average_precision(truth, pred, conf, stretch, t)
    true_pts, pred_pts = _samples(truth, stretch), _samples(pred, stretch)
    lateral = _nearest(pred_pts, truth)
    recall_d = _nearest(true_pts, pred)
    out["lateral_p50_m"] = float(np.median(lateral)) if len(lateral) else float("nan")
    out["lateral_p90_m"] = float(np.percentile(lateral, 90)) if len(lateral) else float("nan")
    for b in BUFFERS:
        key = str(b).replace(".", "_")
        out[f"completeness_{key}"] = float(np.mean(recall_d <= b)) if len(recall_d) else 0.0
        out[f"correctness_{key}"] = float(np.mean(lateral <= b)) if len(lateral) else 0.0
    out["map_km"] = len(pred_pts) * SAMPLE_M / 1000.0
    return out
