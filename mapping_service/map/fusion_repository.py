"""Every query fusion makes: the segments near a map cell, their observations and stored
lines, and the swap of a cell's map lanes for freshly fused ones. Fusion holds one lock
while it writes, so two fusions never write at once (PostgreSQL: a transaction-scoped
advisory lock; SQLite: its write lock, which the session's ``BEGIN IMMEDIATE`` takes at the
start)."""

from __future__ import annotations

from collections.abc import Iterable

from sqlalchemy import delete, func, select, text
from sqlalchemy.orm import Session

from mapping_service.core.tables import (
    Calibration,
    LaneObservation,
    MapLane,
    MapLaneSource,
    Segment,
    SegmentCell,
    TraversalLineRow,
)

#: The advisory lock key fusion holds on PostgreSQL ("LMFU").
FUSION_LOCK = 0x4C4D4655


def lock(session: Session) -> None:
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": FUSION_LOCK})


def members(session: Session, cell: str, statuses: Iterable[str]) -> list[Segment]:
    """The segments in ``statuses`` whose stored lines come near ``cell``, sorted by id."""
    return list(
        session.scalars(
            select(Segment)
            .join(SegmentCell, SegmentCell.segment_id == Segment.id)
            .where(SegmentCell.cell == cell, Segment.status.in_(list(statuses)))
            .order_by(Segment.id)
        )
    )


def cells_of_segments(session: Session, segment_ids: list[str]) -> list[str]:
    """The cells those segments' stored lines come near, sorted."""
    if not segment_ids:
        return []
    found = session.scalars(
        select(SegmentCell.cell).where(SegmentCell.segment_id.in_(segment_ids)).distinct()
    )
    return sorted(found)


def lines_keys(session: Session, segment_ids: list[str], version: str) -> dict[str, int]:
    """Segment -> the first row id of its stored lines: new lines are new rows, so this says
    whether a segment's lines are still those that were read."""
    if not segment_ids:
        return {}
    rows = session.execute(
        select(TraversalLineRow.segment_id, func.min(TraversalLineRow.id))
        .where(
            TraversalLineRow.segment_id.in_(segment_ids),
            TraversalLineRow.pipeline_version == version,
        )
        .group_by(TraversalLineRow.segment_id)
    )
    return {k: int(v) for k, v in rows.all()}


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


def store_lines(
    session: Session, segment_id: str, new: list[TraversalLineRow], cells: list[str]
) -> None:
    """The segment's lines (made from its observations alone) become ``new`` and the cells
    they come near ``cells``, replacing any stored before (by a run of the stage beside
    this one)."""
    drop_lines(session, [segment_id])
    session.add_all(new)
    store_cells(session, segment_id, cells)


def store_cells(session: Session, segment_id: str, cells: list[str]) -> None:
    """The cells the segment's stored lines come near become ``cells``."""
    session.execute(delete(SegmentCell).where(SegmentCell.segment_id == segment_id))
    session.add_all(SegmentCell(segment_id=segment_id, cell=c) for c in cells)
    session.flush()


def drop_lines(session: Session, segment_ids: list[str]) -> list[str]:
    """Those segments' stored lines and cells deleted; returns the cells they were in."""
    if not segment_ids:
        return []
    cells = cells_of_segments(session, segment_ids)
    session.execute(delete(SegmentCell).where(SegmentCell.segment_id.in_(segment_ids)))
    session.execute(delete(TraversalLineRow).where(TraversalLineRow.segment_id.in_(segment_ids)))
    return cells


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


def lane_geometries(session: Session, ids: list[int]) -> list[tuple[int, str]]:
    """``(id, coordinates)`` of those map lanes, by id."""
    if not ids:
        return []
    rows = session.execute(
        select(MapLane.id, MapLane.coordinates).where(MapLane.id.in_(ids)).order_by(MapLane.id)
    )
    return [(int(i), c) for i, c in rows.all()]


def cell_lanes(session: Session, cell: str) -> list[int]:
    """The ids of the map lanes that cell ``cell`` owns."""
    return list(session.scalars(select(MapLane.id).where(MapLane.cell == cell)))


def cells_of(session: Session, ids: list[int]) -> list[str]:
    """The cells that own any of those map lanes, sorted."""
    if not ids:
        return []
    found = session.scalars(select(MapLane.cell).where(MapLane.id.in_(ids)).distinct())
    return sorted(c for c in found if c)


#: What a fused lane says; a kept lane whose values all stay keeps its ``updated_at``.
_FUSED = ("category", "n_observations", "n_detections", "n_contributors", "n_devices",
          "sigma_m", "confidence", "first_seen", "last_seen", "published", "coordinates",
          "min_lon", "min_lat", "max_lon", "max_lat", "cell")  # fmt: skip


def replace_lanes(
    session: Session,
    old: list[int],
    lanes: list[tuple[MapLane, list[str]]],
    keep: dict[int, int] | None = None,
) -> int:
    """The map lanes ``old`` give way to ``lanes`` (each with the segments it came from).
    ``keep`` maps a new lane's index to the old lane it continues (``fusion.lane_identity``):
    that row is updated in place and keeps its id, its ``updated_at`` moving only where a
    value changed. Returns how many lanes went."""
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
