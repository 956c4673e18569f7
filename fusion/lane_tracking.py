"""Each lane followed through a traversal's frames, so that what one frame detects agrees with
what the frames before and after it saw. A detection alone scatters sideways by most of a metre
(nearly independent from frame to frame, ``benchmarks/map_quality_diagnosis.py``), while the
line it saw stays where it is in the world; so every detection is put along the vehicle's own
path as ``(s, d)`` (station, signed offset), linked frame by frame to the track whose latest
detection runs beside it, and each track's offset and height are smoothed along the station
(a robust local-linear fit under a Gaussian window). Each detection comes back as the track's
smoothed line over the stretch it covered. A track seen in too few frames is a flicker of the
detector, not a line, and is dropped."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion.traversal_lines import path_frame
from fusion.types import FrameLane
from geometry.polyline import arc_length

#: OpenLane's kerb categories: a kerb never continues a painted line's track, nor the reverse.
KERBS = (20, 21)


@dataclass(frozen=True)
class TrackingConfig:
    #: A detection continues a track when its median offset lies within this (m) of the
    #: track's latest ``link_members`` detections (their mean) over the stations it covers.
    link_m: float = 1.75
    link_members: int = 3
    #: Only a detection's nearest stretch (m along it) is compared when linking.
    link_range_m: float = 25.0
    #: A track with no detection in this many successive detected frames has ended.
    max_miss: int = 3
    #: A track needs detections in this many frames; fewer is a flicker, dropped.
    min_frames: int = 3
    #: The smoothing window along the station: its standard deviation (m).
    bandwidth_m: float = 6.0
    #: Huber scale (m) of the robust fit's residuals.
    huber_m: float = 0.3
    #: A point's weight halves at this distance (m) along its detection from its nearest point.
    range_half_weight_m: float = 30.0


@dataclass(frozen=True)
class TrackedLane:
    lane: FrameLane  # the detection, its points moved onto its track's smoothed line
    source: int  # its index among the detections given
    track: int


@dataclass
class _Track:
    members: list[int]
    last_rank: int
    kerb: bool


def _same_kind(a: int, b: bool) -> bool:
    return (a in KERBS) == b


def _gap(latest: list[np.ndarray], near: np.ndarray) -> float:
    """Median lateral gap between a detection's near ``(s, d)`` and the mean of a track's
    latest detections (stations beyond one's ends take its nearest offset)."""
    ref = np.zeros(len(near))
    for sd in latest:
        order = np.argsort(sd[:, 0])
        ref += np.interp(near[:, 0], sd[order, 0], sd[order, 1]) / len(latest)
    return float(abs(np.median(near[:, 1] - ref)))


def associate(lanes: Sequence[FrameLane], sd: list[np.ndarray], cfg: TrackingConfig):
    """The tracks as lists of detection indices, linked in frame order (each frame's
    detections to distinct tracks, nearest pairs first)."""
    ranks = {f: r for r, f in enumerate(sorted({ln.frame_index for ln in lanes}))}
    near = [p[arc_length(ln.points[:, :2]) <= cfg.link_range_m] for ln, p in zip(lanes, sd)]
    tracks: list[_Track] = []
    by_frame: dict[int, list[int]] = {}
    for i, ln in enumerate(lanes):
        by_frame.setdefault(ranks[ln.frame_index], []).append(i)
    for rank in sorted(by_frame):
        live = [t for t in tracks if rank - t.last_rank <= cfg.max_miss]
        pairs = sorted(
            (_gap([sd[m] for m in t.members[-cfg.link_members :]], near[i]), i, k)
            for i in by_frame[rank]
            for k, t in enumerate(live)
            if len(near[i]) and _same_kind(lanes[i].category, t.kerb)
        )
        used_i, used_t = set(), set()
        for gap, i, k in pairs:
            if gap <= cfg.link_m and i not in used_i and k not in used_t:
                live[k].members.append(i)
                live[k].last_rank = rank
                used_i.add(i), used_t.add(k)
        for i in by_frame[rank]:
            if i not in used_i:
                tracks.append(_Track([i], rank, lanes[i].category in KERBS))
    return [t.members for t in tracks]


def smooth(s: np.ndarray, y: np.ndarray, w: np.ndarray, at: np.ndarray, bandwidth: float):
    """Local-linear weighted fit of ``y (P, k)`` against ``s (P,)`` at stations ``at (G,)``
    (the weighted mean where the window holds too few stations for a slope)."""
    u = s[None, :] - at[:, None]
    k = np.exp(-0.5 * (u / bandwidth) ** 2) * w[None, :]
    s0, s1, s2 = k.sum(1), (k * u).sum(1), (k * u * u).sum(1)
    t0, t1 = k @ y, (k * u) @ y
    det = s0 * s2 - s1 * s1
    ok = det > 1e-9 * np.maximum(s0 * s2, 1e-12)
    mean = t0 / np.maximum(s0, 1e-12)[:, None]
    slope_fit = (s2[:, None] * t0 - s1[:, None] * t1) / np.where(ok, det, 1.0)[:, None]
    return np.where(ok[:, None], slope_fit, mean)


def _smooth_track(members, lanes, sd, cfg: TrackingConfig) -> list[np.ndarray]:
    """The smoothed ``(d, z)`` at every point of every member, one array each."""
    s = np.concatenate([sd[i][:, 0] for i in members])
    y = np.concatenate([np.column_stack([sd[i][:, 1], lanes[i].points[:, 2]]) for i in members])
    along = np.concatenate([arc_length(lanes[i].points[:, :2]) for i in members])
    conf = np.concatenate([np.full(len(sd[i]), max(lanes[i].confidence, 1e-3)) for i in members])
    w0 = conf / (1.0 + (along / cfg.range_half_weight_m) ** 2)
    grid = np.arange(s.min(), s.max() + 1.0, 1.0)
    w = w0
    for _ in range(3):
        fit = smooth(s, y, w, grid, cfg.bandwidth_m)
        resid = np.abs(y[:, 0] - np.interp(s, grid, fit[:, 0]))
        w = w0 * np.minimum(1.0, cfg.huber_m / np.maximum(resid, 1e-9))
    dz = np.column_stack([np.interp(s, grid, fit[:, 0]), np.interp(s, grid, fit[:, 1])])
    return np.split(dz, np.cumsum([len(sd[i]) for i in members])[:-1])


def track_lanes(
    lanes: Sequence[FrameLane], path: np.ndarray, cfg: TrackingConfig | None = None
) -> list[TrackedLane]:
    """The detections of one traversal (ENU, any order) that belong to a track of at least
    ``min_frames`` frames, each moved onto its track's smoothed line, in the order given.
    ``path`` ``(n, 2+)`` is where the vehicle drove (ENU)."""
    cfg = cfg or TrackingConfig()
    keep = [i for i, ln in enumerate(lanes) if len(ln.points) >= 2]
    if not keep or path is None or len(path) < 2 or arc_length(path[:, :2])[-1] < 1.0:
        return []
    frame = path_frame(path)
    sub = [lanes[i] for i in keep]
    sd = [np.column_stack(frame.project(ln.points)) for ln in sub]
    out = []
    for t, members in enumerate(associate(sub, sd, cfg)):
        if len({sub[i].frame_index for i in members}) < cfg.min_frames:
            continue
        for i, dz in zip(members, _smooth_track(members, sub, sd, cfg)):
            xy = frame.point(sd[i][:, 0], dz[:, 0])
            moved = dataclasses.replace(sub[i], points=np.column_stack([xy, dz[:, 1]]))
            out.append(TrackedLane(moved, keep[i], t))
    return sorted(out, key=lambda r: r.source)
