"""Each lane followed through a traversal's frames, so that what one frame detects agrees with
what the frames before and after it saw. A detection alone scatters sideways by most of a metre
(nearly independent from frame to frame, ``benchmarks/map_quality_diagnosis.py``), while the
line it saw stays where it is in the world; so every detection is put along the vehicle's own
path as ``(s, d)`` (station, signed offset), linked frame by frame to the track whose latest
detections run beside it, and each track's offset and height are smoothed along the station
(a robust local-linear fit under a Gaussian window). Each detection comes back as the track's
smoothed line over the stretch it covered, up to ``near_m`` along it: further out a detection
is too unsure to keep (in corners the network's lines run straight on and bend off by metres;
fusion reads only the nearest 35 m of each anyway). A track seen in too few frames is a flicker
of the detector, not a line, and is dropped."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion.traversal_lines import path_frame
from fusion.types import FrameLane
from geometry.openlane import KERB_CATEGORIES
from geometry.polyline import arc_length


@dataclass(frozen=True)
class TrackingConfig:
    #: A detection continues a track when its median offset lies within this (m) of the
    #: track's latest ``link_members`` detections (their mean) over the stations it covers.
    link_m: float = 1.2
    link_members: int = 3
    #: Only a detection's nearest stretch (m along it) is linked, smoothed and kept. These and
    #: the limits below were chosen on three of the map-quality recordings detected again
    #: with the true cameras (as ``benchmarks/map_quality_diagnosis.py --redetect``): with
    #: 35 m, 1.75 m, 6 m and 3 frames the fused lines' lateral p50 fell from 0.51 m (untracked)
    #: to 0.47 m; with these to 0.29 m (AP@1.0 m 0.58 -> 0.54, completeness within 0.5 m 0.55
    #: -> 0.59).
    near_m: float = 25.0
    #: A track with no detection in this many successive detected frames has ended.
    max_miss: int = 3
    #: A track needs detections in this many frames; fewer is a flicker, dropped.
    min_frames: int = 4
    #: The smoothing window along the station: its standard deviation (m).
    bandwidth_m: float = 4.0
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


def _gap(latest: list[np.ndarray], sd: np.ndarray) -> float:
    """Median lateral gap between a detection's ``(s, d)`` and a track's latest detections
    over the stations both cover (each station against the mean of those covering it); inf
    where they share no station."""
    total, count = np.zeros(len(sd)), np.zeros(len(sd))
    for other in latest:
        order = np.argsort(other[:, 0])
        s, d = other[order, 0], other[order, 1]
        inside = (sd[:, 0] >= s[0]) & (sd[:, 0] <= s[-1])
        total[inside] += np.interp(sd[inside, 0], s, d)
        count[inside] += 1
    both = count > 0
    if both.sum() < 2:
        return np.inf
    return float(abs(np.median(sd[both, 1] - total[both] / count[both])))


def associate(lanes: Sequence[FrameLane], sd: list[np.ndarray], cfg: TrackingConfig):
    """The tracks as lists of detection indices, linked in frame order (each frame's
    detections to distinct tracks, nearest pairs first)."""
    ranks = {f: r for r, f in enumerate(sorted({ln.frame_index for ln in lanes}))}
    tracks: list[_Track] = []
    by_frame: dict[int, list[int]] = {}
    for i, ln in enumerate(lanes):
        by_frame.setdefault(ranks[ln.frame_index], []).append(i)
    live: list[_Track] = []  # the tracks that may still continue
    for rank in sorted(by_frame):
        live = [t for t in live if rank - t.last_rank <= cfg.max_miss]
        pairs = sorted(
            (_gap([sd[m] for m in t.members[-cfg.link_members :]], sd[i]), i, k)
            for i in by_frame[rank]
            for k, t in enumerate(live)
            if (lanes[i].category in KERB_CATEGORIES) == t.kerb  # a kerb continues a kerb only
        )
        used_i, used_t = set(), set()
        for gap, i, k in pairs:
            if gap <= cfg.link_m and i not in used_i and k not in used_t:
                live[k].members.append(i)
                live[k].last_rank = rank
                used_i.add(i), used_t.add(k)
        for i in by_frame[rank]:
            if i not in used_i:
                tracks.append(_Track([i], rank, lanes[i].category in KERB_CATEGORIES))
                live.append(tracks[-1])
    return [t.members for t in tracks]


#: The Gaussian window is cut at this many bandwidths, and the stations are fitted this many at
#: a time, so that memory stays bounded on a track of any length.
WINDOW_CUT, CHUNK = 5.0, 256


def smooth(s: np.ndarray, y: np.ndarray, w: np.ndarray, at: np.ndarray, bandwidth: float):
    """Local-linear weighted fit of ``y (P, k)`` against ``s (P,)`` at stations ``at (G,)``
    (the weighted mean where the window holds too few stations for a slope)."""
    order = np.argsort(s)
    s, y, w = s[order], y[order], w[order]
    reach = WINDOW_CUT * bandwidth
    out = np.zeros((len(at), y.shape[1]))
    for c in range(0, len(at), CHUNK):
        g = at[c : c + CHUNK]
        lo, hi = np.searchsorted(s, [g.min() - reach, g.max() + reach])
        u = s[None, lo:hi] - g[:, None]
        k = np.exp(-0.5 * (u / bandwidth) ** 2) * w[None, lo:hi]
        s0, s1, s2 = k.sum(1), (k * u).sum(1), (k * u * u).sum(1)
        t0, t1 = k @ y[lo:hi], (k * u) @ y[lo:hi]
        det = s0 * s2 - s1 * s1
        ok = det > 1e-9 * np.maximum(s0 * s2, 1e-12)
        mean = t0 / np.maximum(s0, 1e-12)[:, None]
        slope_fit = (s2[:, None] * t0 - s1[:, None] * t1) / np.where(ok, det, 1.0)[:, None]
        out[c : c + CHUNK] = np.where(ok[:, None], slope_fit, mean)
    return out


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
    if path is None or len(path) < 2 or arc_length(path[:, :2])[-1] < 1.0:
        return []
    keep, sub = [], []
    for i, ln in enumerate(lanes):
        near = ln.points[arc_length(ln.points[:, :2]) <= cfg.near_m]
        if len(near) >= 2:
            keep.append(i), sub.append(dataclasses.replace(ln, points=near))
    if not sub:
        return []
    frame = path_frame(path)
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
