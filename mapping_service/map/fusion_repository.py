"""Every query fusion makes: the segments that overlap (the area a new segment touches, grown
until nothing outside it overlaps it), their observations and stored lines, and the swap of
the map lanes they made for freshly fused ones. Fusion holds one lock while it writes, so two
fusions never write at once (PostgreSQL: a transaction-scoped advisory lock; SQLite: its write
lock, which the session's ``BEGIN IMMEDIATE`` takes at the start)."""

from __future__ import annotations

from collections.abc import Iterable

from sqlalchemy import delete, select, text
from sqlalchemy.orm import Session

from mapping_service.core.tables import (
    Calibration,
    LaneObservation,
    MapLane,
    MapLaneSource,
    Segment,
    TraversalLineRow,
)

#: The advisory lock key fusion holds on PostgreSQL ("LMFU").
FUSION_LOCK = 0x4C4D4655
#: Boxes this close (degrees, about 20 m) count as overlapping.
MARGIN_DEG = 2e-4


def lock(session: Session) -> None:
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": FUSION_LOCK})


def _overlapping(session: Session, box, statuses: Iterable[str]) -> list[Segment]:
    a, b, c, d = box
    m = MARGIN_DEG
    return list(
        session.scalars(
            select(Segment).where(
                Segment.status.in_(list(statuses)),
                Segment.min_lon <= c + m,
                Segment.max_lon >= a - m,
                Segment.min_lat <= d + m,
                Segment.max_lat >= b - m,
            )
        )
    )


def component(session: Session, seeds: list[Segment], statuses: Iterable[str]) -> list[Segment]:
    """The seeds and every segment in ``statuses`` that overlaps them, directly or through
    others, sorted by id: the area fusion redoes."""
    statuses = list(statuses)
    found = {s.id: s for s in seeds if s.min_lon is not None}
    frontier = list(found.values())
    while frontier:
        seg = frontier.pop()
        box = (seg.min_lon, seg.min_lat, seg.max_lon, seg.max_lat)
        for other in _overlapping(session, box, statuses):
            if other.id not in found:
                found[other.id] = other
                frontier.append(other)
    return [found[k] for k in sorted(found)]


def observations(session: Session, segment_ids: list[str], version: str) -> list[LaneObservation]:
    return list(
        session.scalars(
            select(LaneObservation)
            .where(
                LaneObservation.segment_id.in_(segment_ids),
                LaneObservation.pipeline_version == version,
            )
            .order_by(
                LaneObservation.segment_id, LaneObservation.frame_index, LaneObservation.lane_index
            )
        )
    )


def traversal_lines(
    session: Session, segment_ids: list[str], version: str
) -> dict[str, list[TraversalLineRow]]:
    """The stored lines of those segments that have them."""
    out: dict[str, list[TraversalLineRow]] = {}
    rows = session.scalars(
        select(TraversalLineRow)
        .where(
            TraversalLineRow.segment_id.in_(segment_ids),
            TraversalLineRow.pipeline_version == version,
        )
        .order_by(TraversalLineRow.segment_id, TraversalLineRow.line_index)
    )
    for row in rows:
        out.setdefault(row.segment_id, []).append(row)
    return out


def store_traversal_lines(session: Session, new: list[TraversalLineRow]) -> None:
    """Stores segments' lines (made from their observations alone), replacing any a fusion
    beside this one stored for the same segments meanwhile."""
    segments = sorted({r.segment_id for r in new})
    if segments:
        session.execute(
            delete(TraversalLineRow).where(
                TraversalLineRow.segment_id.in_(segments),
                TraversalLineRow.pipeline_version.in_(sorted({r.pipeline_version for r in new})),
            )
        )
        session.add_all(new)


def verdicts(session: Session, segment_ids: list[str]) -> dict[str, str]:
    rows = session.execute(
        select(Calibration.segment_id, Calibration.verdict).where(
            Calibration.segment_id.in_(segment_ids)
        )
    )
    return dict(rows.all())


def lanes_of(session: Session, segment_ids: list[str]) -> list[int]:
    """The ids of the map lanes any of the segments went into."""
    return list(
        session.scalars(
            select(MapLaneSource.map_lane_id)
            .where(MapLaneSource.segment_id.in_(segment_ids))
            .distinct()
        )
    )


def lane_geometries(session: Session, segment_ids: list[str]) -> list[tuple[int, str]]:
    """``(id, coordinates)`` of the map lanes any of the segments went into, by id."""
    ids = lanes_of(session, segment_ids)
    if not ids:
        return []
    rows = session.execute(
        select(MapLane.id, MapLane.coordinates).where(MapLane.id.in_(ids)).order_by(MapLane.id)
    )
    return [(int(i), c) for i, c in rows.all()]


#: What a fused lane says; a kept lane whose values all stay keeps its ``updated_at``.
_FUSED = ("category", "n_observations", "n_detections", "n_contributors", "n_devices",
          "sigma_m", "confidence", "first_seen", "last_seen", "published", "coordinates",
          "min_lon", "min_lat", "max_lon", "max_lat")  # fmt: skip


def replace_lanes(
    session: Session,
    segment_ids: list[str],
    lanes: list[tuple[MapLane, list[str]]],
    keep: dict[int, int] | None = None,
) -> int:
    """The map lanes made from any of ``segment_ids`` give way to ``lanes`` (each with the
    segments it came from). ``keep`` maps a new lane's index to the old lane it continues
    (``fusion.lane_identity``): that row is updated in place and keeps its id, its
    ``updated_at`` moving only where a value changed. Returns how many lanes went."""
    old = lanes_of(session, segment_ids)
    kept = {j: i for j, i in (keep or {}).items() if i in set(old)}
    gone = sorted(set(old) - set(kept.values()))
    if old:
        session.execute(delete(MapLaneSource).where(MapLaneSource.map_lane_id.in_(old)))
    if gone:
        session.execute(delete(MapLane).where(MapLane.id.in_(gone)))
    for j, (lane, sources) in enumerate(lanes):
        if j in kept:
            row = session.get(MapLane, kept[j])
            if any(getattr(row, k) != getattr(lane, k) for k in _FUSED):
                for k in _FUSED:
                    setattr(row, k, getattr(lane, k))
                row.updated_at = lane.updated_at
            lane_id = row.id
        else:
            session.add(lane)
            session.flush()
            lane_id = lane.id
        session.add_all(MapLaneSource(map_lane_id=lane_id, segment_id=s) for s in sources)
    return len(gone)
