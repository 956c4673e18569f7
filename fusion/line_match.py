"""The two operations fusion is built from: whether a line runs along another one (and how
closely), and the robust weighted mean of many lines along one reference, station by station.
Both work in a ``StationFrame`` of the reference, so they follow bends and either direction of
travel alike."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from geometry.polyline import arc_length
from geometry.station_frame import StationFrame

#: Robust-mean iterations (Huber weights, each from the previous mean).
IRLS_STEPS = 3
#: A line that starts within this (m) of where another ends, in line with it, continues it.
CONTINUE_M = 5.0
#: Smoothing along the line (stations) of the averaged offsets.
SMOOTH_STATIONS = 1.5


@dataclass(frozen=True)
class Overlap:
    length_m: float  # the stretch of the reference the line runs along
    lateral_m: float  # median distance between them there
    angle_rad: float  # how far the line turns away from the reference


def overlap(frame: StationFrame, points: np.ndarray) -> Overlap | None:
    """How ``points`` (a line, in order) lie along the reference, continued ``CONTINUE_M``
    beyond its ends (so that a line taking over where the reference ends runs along it);
    None where they do not lie beside it at all."""
    s, d = frame.project(points)
    inside = (s >= -CONTINUE_M) & (s <= frame.length + CONTINUE_M)
    if inside.sum() < 2:
        return None
    s, d = s[inside], d[inside]
    length = float(s.max() - s.min())
    if length < 1e-3:
        return None
    slope = np.polyfit(s, d, 1)[0] if len(s) > 2 else (d[-1] - d[0]) / (s[-1] - s[0])
    return Overlap(length, float(np.median(np.abs(d))), float(np.arctan(abs(slope))))


def matches(frame: StationFrame, points: np.ndarray, lateral_m, heading_deg, overlap_m):
    """The overlap when ``points`` run along the reference within the limits, else None."""
    if not frame.near(points[:: max(1, len(points) // 8)], lateral_m):
        return None
    o = overlap(frame, points)
    if o is None or o.lateral_m > lateral_m or o.angle_rad > np.radians(heading_deg):
        return None
    shorter = min(frame.length, float(arc_length(points[:, :2])[-1]))
    return o if o.length_m >= min(overlap_m, 0.5 * shorter) else None


@dataclass(frozen=True)
class StationMean:
    """One stretch of averaged line: points every station, what supports each, and the
    weighted spread of the lines about the mean (nan where one line alone is behind it)."""

    points: np.ndarray  # (M, 3)
    support: np.ndarray  # (M,)
    spread: np.ndarray  # (M,)


def station_mean(
    frame: StationFrame,
    members: list[tuple[np.ndarray, np.ndarray]],
    station_m: float,
    huber_m: float,
    max_gap_m: float,
) -> list[StationMean]:
    """The robust weighted mean of ``members`` (each ``(points (n, 3), weights (n,))``) along
    the reference: offsets and heights averaged per station with Huber weights of scale
    ``huber_m``, smoothed along the line, and cut where no member covers more than
    ``max_gap_m``. Returns the stretches in the reference's direction."""
    pts = np.concatenate([m[0] for m in members])
    w0 = np.concatenate([m[1] for m in members]).astype(float)
    s, d = frame.project(pts)
    j = np.floor(s / station_m + 0.5).astype(int)
    j -= j.min()
    n = int(j.max()) + 1
    w = w0.copy()
    for _ in range(IRLS_STEPS):
        total = np.bincount(j, w, n)
        mean = np.bincount(j, w * d, n) / np.maximum(total, 1e-12)
        r = np.abs(d - mean[j])
        w = w0 * np.minimum(1.0, huber_m / np.maximum(r, 1e-9))
    total = np.bincount(j, w, n)
    z = np.bincount(j, w * pts[:, 2], n) / np.maximum(total, 1e-12)
    spread = np.sqrt(np.bincount(j, w * (d - mean[j]) ** 2, n) / np.maximum(total, 1e-12))
    lines = np.bincount(j, np.ones_like(d), n)
    support = np.bincount(j, w0, n)
    covered = support > 0
    sw = _smooth(np.where(covered, total, 0.0))
    smooth_d = _smooth(np.where(covered, total * mean, 0.0)) / np.maximum(sw, 1e-12)
    smooth_z = _smooth(np.where(covered, total * z, 0.0)) / np.maximum(sw, 1e-12)
    s0 = (np.floor(s.min() / station_m + 0.5)) * station_m
    stations = s0 + np.arange(n) * station_m
    out = []
    for lo, hi in _runs(covered, max(1, round(max_gap_m / station_m))):
        idx = np.arange(lo, hi)
        keep = covered[idx]
        dd = np.interp(idx, idx[keep], smooth_d[idx][keep])
        zz = np.interp(idx, idx[keep], smooth_z[idx][keep])
        xy = frame.point(stations[idx], dd)
        spread_run = np.where(lines[idx] >= 2, spread[idx], np.nan)
        out.append(StationMean(np.column_stack([xy, zz]), support[idx], spread_run))
    return [m for m in out if len(m.points) >= 2]


def _smooth(values: np.ndarray) -> np.ndarray:
    return gaussian_filter1d(values, SMOOTH_STATIONS, mode="nearest")


def _runs(covered: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """``[lo, hi)`` runs of covered stations, bridging gaps of up to ``max_gap`` stations."""
    idx = np.flatnonzero(covered)
    if len(idx) == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > max_gap)
    starts = np.concatenate([[idx[0]], idx[cuts + 1]])
    ends = np.concatenate([idx[cuts], [idx[-1]]]) + 1
    return list(zip(starts.tolist(), ends.tolist()))
