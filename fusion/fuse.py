"""Fusion of many traversals into one set of lane lines (pure: no database, ENU metres in and
out). Each traversal's frames first become its own lines (``traversal_lines``). The
traversals are then placed against each other (``pose_graph``: every overlapping pair
registered, all shifts solved at once, robustly), and the map is seeded traversal by
traversal, longest first: its lines join the map line they run along or start new ones.
Corrections and map lines are then alternately re-estimated: each traversal registered to
the map along its own path (``registration``: a shift at knots every ``knot_m``), the
corrections centred on the fleet's local mean (``local_gauge``), the lines averaged again;
the lines are re-associated once with the settled corrections, lines that turned out to be
one merged, and each lane says how many traversals drove past it unseeing since it was last
seen (``change``). Every order in the algorithm is set by the data (lengths, segment ids),
never by arrival, so the same traversals give the same map."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from fusion.change import missed_since_seen, paths
from fusion.line_match import StationMean, matches, station_mean
from fusion.offsets import MapPoints, local_gauge, search_offset
from fusion.pose_graph import relative_offsets, solve_offsets
from fusion.registration import Correction, register
from fusion.traversal_lines import traversal_lines
from fusion.types import (
    FusedLane,
    FusionConfig,
    FusionResult,
    Traversal,
    TraversalLine,
)
from geometry.polyline import bounding_box, boxes_near
from geometry.station_frame import StationFrame

#: A traversal line's support is capped here, so that every traversal counts about once.
SUPPORT_CAP = 2.0
#: A traversal saw a lane (for ``change``) where its lines ran along this share of it.
SEEN_SHARE = 0.5
#: Map lines closer than this (m) along a common stretch are one line.
DUPLICATE_M = 0.5
#: A line joining a map line refits it at once where it reaches this far (m) past its ends.
EXTEND_M = 2.0


@dataclass(eq=False)  # compared by identity: they hold arrays
class _MapLine:
    members: list[tuple[Traversal, TraversalLine]]
    pieces: list[StationMean]
    frame: StationFrame

    @property
    def box(self) -> np.ndarray:
        """``(4,)`` min x, min y, max x, max y of the line (cached until the frame changes)."""
        if getattr(self, "_box_of", None) is not self.frame:
            self._box, self._box_of = bounding_box(self.frame.dense), self.frame
        return self._box


def _shifted(line: TraversalLine, corr: Correction) -> np.ndarray:
    shift = corr.of_line(line)
    return line.points + np.column_stack([shift, np.zeros(len(shift))])


def _refit(m: _MapLine, offsets: dict[str, Correction], cfg: FusionConfig) -> None:
    members = [
        (_shifted(ln, offsets[t.segment_id]), t.weight * np.minimum(ln.support, SUPPORT_CAP))
        for t, ln in m.members
    ]
    m.pieces = station_mean(m.frame, members, cfg.station_m, cfg.huber_m, cfg.max_gap_m)
    if m.pieces:
        m.frame = StationFrame(max(m.pieces, key=lambda p: len(p.points)).points)


def _new_line(t: Traversal, line: TraversalLine, offset: Correction) -> _MapLine:
    pts = _shifted(line, offset)
    return _MapLine([(t, line)], [StationMean(pts, line.support, np.full(len(pts), np.nan))],
                    StationFrame(pts))  # fmt: skip


def _points(lines: list[TraversalLine], corr: Correction) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([_shifted(ln, corr)[:, :2] for ln in lines])
    return pts, np.concatenate([np.minimum(ln.support, SUPPORT_CAP) for ln in lines])


def _shared(map_lines: list[_MapLine]) -> MapPoints | None:
    """The map lines more than one traversal saw (all of them while there are none)."""
    shared = [p.points for m in map_lines if len(m.members) > 1 for p in m.pieces]
    return MapPoints.of(shared or [p.points for m in map_lines for p in m.pieces])


def _associate(order, lines, offsets, cfg: FusionConfig, prior=None, search=True) -> list[_MapLine]:
    """Map lines built traversal by traversal. Each traversal's correction is moved by the
    rigid shift searched for against ``prior`` (an earlier map) when given, else against the
    map built so far."""
    map_lines: list[_MapLine] = []
    stale: dict[int, _MapLine] = {}  # lines joined by one that did not lengthen them

    def refit_stale() -> None:
        for m in stale.values():
            _refit(m, offsets, cfg)
        stale.clear()

    for t in order:
        own = sorted(lines[t.segment_id], key=lambda ln: -len(ln.points))
        if not own:
            continue
        o = offsets[t.segment_id]
        if search and prior is None:
            refit_stale()
        ref = prior if prior is not None else _shared(map_lines) if map_lines else None
        if ref is not None and search:
            o.move(search_offset(*_points(own, o), ref, cfg))
        for line in own:
            pts = _shifted(line, o)
            best, lateral = None, np.inf
            for k in _near(pts, map_lines):
                m = map_lines[k]
                ov = matches(m.frame, pts, cfg.map_match_m, cfg.match_heading_deg,
                             cfg.match_overlap_m)  # fmt: skip
                if ov is not None and ov.lateral_m < lateral:
                    best, lateral = m, ov.lateral_m
            if best is None:
                map_lines.append(_new_line(t, line, o))
                continue
            best.members.append((t, line))
            # The line's frame is what later lines are matched against: it is refitted at
            # once where the new member lengthens it, at the end where it only adds to it.
            ends, _ = best.frame.project(pts[[0, -1]])
            if ends.min() < -EXTEND_M or ends.max() > best.frame.length + EXTEND_M:
                stale.pop(id(best), None)
                _refit(best, offsets, cfg)
            else:
                stale[id(best)] = best
    refit_stale()
    return map_lines


def _settle(order, lines, offsets, map_lines, cfg: FusionConfig, rounds: int) -> None:
    """Alternates: every traversal registered to the current map (``fusion.registration``),
    the corrections' local mean taken out of every knot (``local_gauge``), the map lines
    re-averaged with them."""
    for _ in range(rounds):
        ref = _shared(map_lines)
        if ref is None:
            return
        shifts, weights, centres = {}, {}, {}
        for t in order:
            own = lines[t.segment_id]
            if own:
                corr = offsets[t.segment_id]
                w = [np.minimum(ln.support, SUPPORT_CAP) for ln in own]
                register(corr, own, w, ref, cfg)
                for k, support in enumerate(corr.support(own, w)):
                    key = (t.segment_id, k)
                    shifts[key], centres[key] = corr.shifts[k], corr.where[k]
                    weights[key] = t.weight * float(support)
        centred = local_gauge(shifts, centres, weights)
        for (sid, k), shift in centred.items():
            corr = offsets[sid]
            if corr.anchor is not None:
                corr.anchor[k] += shift - corr.shifts[k]
            corr.shifts[k] = shift
        for m in map_lines:
            _refit(m, offsets, cfg)


def _same_line(a: _MapLine, b: _MapLine, cfg: FusionConfig) -> bool:
    """Whether two map lines are one: either runs along the other (both ways are asked: where
    one only continues the other, the shorter's straight extension fits the bend better)."""
    limits = (DUPLICATE_M, cfg.match_heading_deg, cfg.match_overlap_m)
    return bool(
        matches(a.frame, b.frame.dense, *limits) or matches(b.frame, a.frame.dense, *limits)
    )


def _merge_duplicates(map_lines: list[_MapLine], offsets, cfg: FusionConfig) -> list[_MapLine]:
    """Joins map lines that are one, until none are (each line is compared with the lines
    whose boxes come near its own only)."""
    merged = True
    while merged:
        merged = False
        i = 0
        while i < len(map_lines):
            a, grew = map_lines[i], False
            near = _near(a.frame.dense, map_lines[i + 1 :])
            for j in sorted((i + 1 + k for k in near), reverse=True):
                b = map_lines[j]
                if b.pieces and _same_line(a, b, cfg):
                    a.members += b.members
                    del map_lines[j]
                    grew = merged = True
            if grew:
                _refit(a, offsets, cfg)
            i += 1
    return map_lines


def _near(points: np.ndarray, map_lines: list[_MapLine], margin: float = 6.0) -> list[int]:
    """The indices of the map lines whose boxes come within ``margin`` of the points' box."""
    if not map_lines:
        return []
    return boxes_near(bounding_box(points), np.array([m.box for m in map_lines]), margin).tolist()


def fuse(
    traversals: list[Traversal],
    cfg: FusionConfig | None = None,
    lines: dict[str, list[TraversalLine]] | None = None,
) -> FusionResult:
    """The map lanes of ``traversals``; ``lines`` are their ``traversal_lines`` where these
    were computed before (each depends on its own traversal only)."""
    cfg = cfg or FusionConfig()
    whole = sorted(traversals, key=lambda t: t.segment_id)
    lines = dict(lines or {})
    for t in whole:
        if t.segment_id not in lines:
            lines[t.segment_id] = traversal_lines(t, cfg)
    length = {k: round(sum(len(ln.points) for ln in v), 1) for k, v in lines.items()}
    order = sorted(whole, key=lambda t: (-length[t.segment_id], t.segment_id))
    offsets = {
        t.segment_id: Correction.along(lines[t.segment_id], t.path, cfg.knot_m) for t in order
    }
    placed = False
    if cfg.pairwise:  # every traversal placed against the others first (fusion.pose_graph)
        ids = [t.segment_id for t in order]
        pairs = relative_offsets(ids, lines, cfg, SUPPORT_CAP)
        for sid, shift in zip(ids, solve_offsets(len(ids), pairs, cfg)):
            offsets[sid].move(shift)
        placed = bool(pairs)
    map_lines = _associate(order, lines, offsets, cfg, search=not placed)
    _settle(order, lines, offsets, map_lines, cfg, cfg.rounds)
    # Once more from the settled map: a traversal placed a lane off while the map was young
    # finds its place now, and the lines are grouped again with the settled offsets.
    map_lines = _associate(order, lines, offsets, cfg, prior=_shared(map_lines))
    _settle(order, lines, offsets, map_lines, cfg, cfg.rounds)
    map_lines = _merge_duplicates(map_lines, offsets, cfg)
    trees = paths(order)
    lanes = [lane for m in map_lines for lane in _summaries(m, offsets, cfg, order, trees)]
    return FusionResult(lanes, {k: c.mean() for k, c in offsets.items()})


def _summaries(m: _MapLine, offsets, cfg: FusionConfig, order, trees) -> list[FusedLane]:
    out = []
    for piece in m.pieces:
        frame = StationFrame(piece.points)
        found = [
            (t, ln, matches(frame, _shifted(ln, offsets[t.segment_id]), cfg.map_match_m,
                            cfg.match_heading_deg, cfg.match_overlap_m))
            for t, ln in m.members
        ]  # fmt: skip
        near = [(t, ln) for t, ln, o in found if o is not None]
        if not near:
            continue
        trav = {t.segment_id: t for t, _ in near}
        # Seen, for change, by the traversals whose lines ran along half of it at least (a
        # stray detection beside a line that is gone does not keep it).
        along: Counter = Counter()
        for t, _, o in found:
            along[t.segment_id] += o.length_m if o is not None else 0.0
        seen = {k for k, v in along.items() if v >= SEEN_SHARE * frame.length}
        votes: Counter = Counter()
        for t, ln in near:
            votes[ln.category] += t.weight * len(ln.points)
        n = len(trav)
        spread = piece.spread[np.isfinite(piece.spread)]
        last = max(t.seen_at for t in trav.values())
        first = min(t.seen_at for t in trav.values())
        seen_last = max((trav[k].seen_at for k in seen), default=first)
        missed = missed_since_seen(piece.points, seen, seen_last, order, trees, cfg)
        out.append(
            FusedLane(
                points=piece.points,
                category=min(votes, key=lambda c: (-votes[c], c)),
                n_observations=n,
                n_detections=sum(ln.n_detections for _, ln in near),
                n_contributors=len({t.contributor_id for t in trav.values()}),
                n_devices=len({t.device_id for t in trav.values()}),
                sigma_m=float(np.median(spread)) if len(spread) else float("nan"),
                confidence=float(np.mean([ln.confidence for _, ln in near])) * n / (n + 1),
                first_seen=first,
                last_seen=last,
                segment_ids=tuple(sorted(trav)),
                missed_since_seen=missed,
                retired=missed >= cfg.retire_after,
            )
        )
    return out
