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

from sqlalchemy import delete, or_, select, text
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
    that now refer to its blobs). Each key's lock is taken first, in key order, so that a
    concurrent discard either sees the hold or, after this commits, the rows."""
    keys = session.scalars(select(BlobHold.blob_key).where(BlobHold.holder == holder)).all()
    for key in sorted(set(keys)):
        _lock(session, key)
    session.execute(delete(BlobHold).where(BlobHold.holder == holder))


def in_use(session: Session, key: str) -> bool:
    """Whether a segment, a drawn frame or a hold refers to ``key``: one statement, so one
    snapshot (PostgreSQL's READ COMMITTED gives each statement its own)."""
    referred = (
        select(Segment.id).where(or_(Segment.video_key == key, Segment.gps_key == key)).exists()
    )
    drawn = select(SegmentFrame.id).where(SegmentFrame.blob_key == key).exists()
    held = select(BlobHold.id).where(BlobHold.blob_key == key).exists()
    return bool(session.scalar(select(or_(referred, drawn, held))))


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


def discard_all(
    sessions: sessionmaker[Session], store: BlobStore, keys, holder: str | None = None
) -> int:
    """``discard`` for each key, in key order, each in a short transaction of its own (a
    remote delete holds no lock on the others); returns how many blobs were removed."""
    removed = 0
    for key in sorted(set(keys)):
        with unit_of_work(sessions) as session:
            removed += discard(session, store, key, holder)
    return removed


def held_by(sessions: sessionmaker[Session], holder: str) -> list[str]:
    with sessions() as session:
        return list(session.scalars(select(BlobHold.blob_key).where(BlobHold.holder == holder)))


def sweep_stale_holds(
    sessions: sessionmaker[Session], store: BlobStore, older_than: timedelta = STALE_HOLD
) -> int:
    """Releases the holds of uploads (and deletions) that died mid-way, older than
    ``older_than``, and removes their blobs that nothing else refers to; returns how many
    blobs were removed."""
    with sessions() as session:
        stale = session.execute(
            select(BlobHold.holder, BlobHold.blob_key).where(
                BlobHold.created_at < utcnow() - older_than
            )
        ).all()
    removed = 0
    for holder, key in sorted(stale, key=lambda h: h[1]):
        with unit_of_work(sessions) as session:
            removed += discard(session, store, key, holder)
    return removed
