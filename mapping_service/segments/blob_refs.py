"""Who refers to a blob. Blobs are content-addressed, so one file may be the video of several
segments, or be stored by two uploads of the same bytes at once. A blob is removed only when
no row refers to it (a segment's video or GPS, a drawn frame) and no holder holds it: an
upload holds each blob from the moment its hash is known until its segment row is committed
(or it is refused).

Holding and discarding one key are serialised: on PostgreSQL by a transaction-scoped advisory
lock on the key, on SQLite by its single writer (every transaction is ``BEGIN IMMEDIATE``). So
a discard either sees the other upload's hold, or finishes before that upload puts the file
back under its name."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import delete, func, or_, select, text
from sqlalchemy.orm import Session, sessionmaker

from mapping_service.core.blob_store import BlobStore
from mapping_service.core.database import unit_of_work
from mapping_service.core.tables import BlobHold, Segment, SegmentFrame, utcnow

#: A hold older than this belongs to an upload whose process died: no request lasts a day.
STALE_HOLD = timedelta(days=1)


def _lock(session: Session, key: str) -> None:
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(hashtextextended(:k, 0))"), {"k": key})


def hold(sessions: sessionmaker[Session], holder: str, key: str) -> None:
    """Records (and commits) that ``holder`` holds ``key``."""
    with unit_of_work(sessions) as session:
        _lock(session, key)
        session.add(BlobHold(holder=holder, blob_key=key))


def release(session: Session, holder: str) -> None:
    """Drops ``holder``'s holds, in the caller's transaction (the one that commits the rows
    that now refer to its blobs)."""
    session.execute(delete(BlobHold).where(BlobHold.holder == holder))


def in_use(session: Session, key: str) -> bool:
    rows = session.scalar(
        select(func.count())
        .select_from(Segment)
        .where(or_(Segment.video_key == key, Segment.gps_key == key))
    )
    frames = session.scalar(
        select(func.count()).select_from(SegmentFrame).where(SegmentFrame.blob_key == key)
    )
    holds = session.scalar(
        select(func.count()).select_from(BlobHold).where(BlobHold.blob_key == key)
    )
    return bool(rows or frames or holds)


def discard(session: Session, store: BlobStore, key: str, holder: str | None = None) -> bool:
    """Drops ``holder``'s hold on ``key`` and removes the blob if nothing else refers to it or
    holds it; returns whether it was removed. The caller commits."""
    _lock(session, key)
    if holder is not None:
        session.execute(delete(BlobHold).where(BlobHold.holder == holder, BlobHold.blob_key == key))
    if in_use(session, key):
        return False
    store.delete(key)
    return True


def sweep_stale_holds(sessions: sessionmaker[Session], store: BlobStore) -> int:
    """Releases the holds of uploads that died mid-way (older than ``STALE_HOLD``) and removes
    their blobs that nothing else refers to; returns how many blobs were removed."""
    with unit_of_work(sessions) as session:
        stale = session.scalars(
            select(BlobHold).where(BlobHold.created_at < utcnow() - STALE_HOLD)
        ).all()
        removed = 0
        for h in stale:
            session.delete(h)
            session.flush()
            removed += discard(session, store, h.blob_key)
    return removed
