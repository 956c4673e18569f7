"""Every query on segments, calibrations and lane observations."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from calibration.segment_calibration import Verdict
from mapping_service.core.tables import (
    Calibration,
    LaneObservation,
    Segment,
    SegmentCell,
    SegmentFrame,
    TraversalLineRow,
    utcnow,
)


def get(session: Session, segment_id: str, lock: bool = False) -> Segment | None:
    """The segment; with ``lock`` its row is locked until the transaction ends (PostgreSQL's
    ``FOR UPDATE``; SQLite's transactions hold the whole database's write lock already)."""
    return session.get(Segment, segment_id, with_for_update=lock or None, populate_existing=lock)


def find_by_content(session: Session, contributor_id: int, content_sha256: str) -> Segment | None:
    return session.scalar(
        select(Segment).where(
            Segment.contributor_id == contributor_id, Segment.content_sha256 == content_sha256
        )
    )


def find_by_idempotency_key(session: Session, contributor_id: int, key: str) -> Segment | None:
    return session.scalar(
        select(Segment).where(
            Segment.contributor_id == contributor_id, Segment.idempotency_key == key
        )
    )


def of_contributor(
    session: Session, contributor_id: int, limit: int, offset: int = 0
) -> tuple[list[Segment], int]:
    """A page of the contributor's segments, newest first, and how many they have."""
    mine = Segment.contributor_id == contributor_id
    total = session.scalar(select(func.count()).select_from(Segment).where(mine)) or 0
    page = session.scalars(
        select(Segment)
        .where(mine)
        .order_by(Segment.created_at.desc(), Segment.id)
        .limit(limit)
        .offset(offset)
    )
    return list(page), total


def set_status(
    session: Session,
    segment_id: str,
    status: str,
    done: int = 0,
    total: int = 0,
    error: str | None = None,
) -> None:
    session.execute(
        update(Segment)
        .where(Segment.id == segment_id)
        .values(status=status, stage_done=done, stage_total=total, error=error, updated_at=utcnow())
    )


def set_progress(session: Session, segment_id: str, done: int, total: int) -> None:
    session.execute(
        update(Segment)
        .where(Segment.id == segment_id)
        .values(stage_done=done, stage_total=total, updated_at=utcnow())
    )


def touch(session: Session, segment_id: str) -> None:
    """Marks the segment's row as changed now, leaving its state as it is."""
    session.execute(update(Segment).where(Segment.id == segment_id).values(updated_at=utcnow()))


def count_attempt(session: Session, segment_id: str, again: bool) -> None:
    """One more attempt at the segment's stage (``again``), or the first of a new stage."""
    attempts = Segment.attempts + 1 if again else 1
    session.execute(update(Segment).where(Segment.id == segment_id).values(attempts=attempts))


def stuck(session: Session, statuses: Sequence[str], before: datetime) -> list[Segment]:
    """Segments in one of ``statuses`` whose row has not changed since ``before``."""
    return list(
        session.scalars(
            select(Segment).where(Segment.status.in_(statuses), Segment.updated_at < before)
        )
    )


def save_calibration(session: Session, segment_id: str, version: str, result: dict) -> None:
    row = session.get(Calibration, segment_id)
    if row is None:
        row = Calibration(segment_id=segment_id)
        session.add(row)
    row.pipeline_version, row.verdict, row.result = version, result["verdict"], result
    row.created_at = utcnow()


def calibration(session: Session, segment_id: str) -> Calibration | None:
    return session.get(Calibration, segment_id)


def _device_calibrations(session: Session, contributor_id: int, device_id: str, limit: int,
                         *where) -> list[Calibration]:  # fmt: skip
    """The newest ``limit`` calibrations of the device's segments that meet ``where``."""
    return list(
        session.scalars(
            select(Calibration)
            .join(Segment, Segment.id == Calibration.segment_id)
            .where(Segment.contributor_id == contributor_id, Segment.device_id == device_id, *where)
            .order_by(Calibration.created_at.desc())
            .limit(limit)
        )
    )


def device_calibration(session: Session, contributor_id: int, device_id: str) -> Calibration | None:
    """The newest calibration with a focal length fitted for another segment of the same
    device (a known camera given by hand is not borrowed: it may have been taken back)."""
    fitted = Calibration.verdict.in_((Verdict.CALIBRATED, Verdict.LOW_CONFIDENCE))
    rows = _device_calibrations(session, contributor_id, device_id, 50, fitted)
    return next((r for r in rows if (r.result or {}).get("camera_source") != "known"), None)


def device_pairs(
    session: Session, contributor_id: int, device_id: str, other_than: str, limit: int
) -> list[dict]:
    """The focal pairs (``result["pairs"]``) of the newest ``limit`` calibrations of other
    segments of the same device, newest first: each segment kept its own pairs only."""
    others = Calibration.segment_id != other_than
    rows = _device_calibrations(session, contributor_id, device_id, limit, others)
    return [r.result["pairs"] for r in rows if (r.result or {}).get("pairs")]


def replace_observations(
    session: Session, segment_id: str, version: str, rows: list[LaneObservation], path: str
) -> None:
    """The segment's observations of ``version`` become ``rows`` (a rerun replaces, never
    adds), its driven path ``path`` (GeoJSON coordinates) and its box the box they cover."""
    for table in (LaneObservation, TraversalLineRow):  # its lines are made from them
        session.execute(
            delete(table).where(table.segment_id == segment_id, table.pipeline_version == version)
        )
    session.execute(delete(SegmentCell).where(SegmentCell.segment_id == segment_id))
    session.add_all(rows)
    seg = session.get(Segment, segment_id)
    if seg is not None:
        seg.path = path
    if seg is not None and rows:
        seg.min_lon, seg.min_lat = min(r.min_lon for r in rows), min(r.min_lat for r in rows)
        seg.max_lon, seg.max_lat = max(r.max_lon for r in rows), max(r.max_lat for r in rows)


def observations(session: Session, segment_id: str) -> list[LaneObservation]:
    return list(
        session.scalars(
            select(LaneObservation)
            .where(LaneObservation.segment_id == segment_id)
            .order_by(LaneObservation.frame_index, LaneObservation.lane_index)
        )
    )


def replace_frames(session: Session, segment_id: str, rows: list[SegmentFrame]) -> list[str]:
    """The segment's drawn frames become ``rows``; returns the blob keys of the old ones
    (to delete after the commit, those that nothing else holds)."""
    old = list(
        session.scalars(select(SegmentFrame.blob_key).where(SegmentFrame.segment_id == segment_id))
    )
    session.execute(delete(SegmentFrame).where(SegmentFrame.segment_id == segment_id))
    session.add_all(rows)
    return old


def frames(session: Session, segment_id: str) -> list[SegmentFrame]:
    return list(
        session.scalars(
            select(SegmentFrame)
            .where(SegmentFrame.segment_id == segment_id)
            .order_by(SegmentFrame.frame_index)
        )
    )
