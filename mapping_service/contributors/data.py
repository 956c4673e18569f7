"""Deleting a contributor's data, at their request or an operator's: their segments' videos,
GPS tracks, cameras, drawn frames and lane observations go, and so at once do the map lanes
those went into; the segments stay as tombstones (status ``deleted``, nothing of the
recording left). The map lanes are then rebuilt from everyone else's traversals by
``map.refuse_area``, one task per map cell they were in."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import delete, select
from sqlalchemy.orm import Session, sessionmaker

from mapping_service.core.blob_store import BlobStore
from mapping_service.core.database import unit_of_work
from mapping_service.core.queue import REFUSE_TASK
from mapping_service.core.tables import (
    BlobHold,
    Calibration,
    DeviceCamera,
    LaneObservation,
    Segment,
    SegmentFrame,
    utcnow,
)
from mapping_service.map import fusion_repository as fusion_repo
from mapping_service.segments import blob_refs
from mapping_service.segments.status import Status


@dataclass(frozen=True)
class Forgotten:
    segments: int
    observations: int
    map_lanes: int
    #: The map cells to fuse again (send ``REFUSE_TASK`` for each, after commit).
    refuse_from: list[str]
    #: Their blobs, held by the deletion until ``finish`` removes those nothing else needs.
    blobs: list[str]
    contributor_id: int = 0


def forget_contributor(session: Session, contributor_id: int) -> Forgotten:
    fusion_repo.lock(session)
    segs = list(
        session.scalars(
            select(Segment)
            .where(Segment.contributor_id == contributor_id, Segment.status != Status.DELETED)
            .with_for_update()  # a stage finishing now waits, then finds the segment deleted
        )
    )
    ids = [s.id for s in segs]
    # The cameras they gave their devices go too (they name the devices).
    session.execute(delete(DeviceCamera).where(DeviceCamera.contributor_id == contributor_id))
    if not ids:
        return Forgotten(0, 0, 0, [], [])
    # The cells their lanes and lines were in are fused again from everyone else's.
    lanes = fusion_repo.lanes_of(session, ids)
    cells = set(fusion_repo.cells_of(session, lanes)) | set(fusion_repo.drop_lines(session, ids))
    n_lanes = fusion_repo.replace_lanes(session, lanes, [])
    n_obs = session.execute(delete(LaneObservation).where(LaneObservation.segment_id.in_(ids)))
    session.execute(delete(Calibration).where(Calibration.segment_id.in_(ids)))
    keys = {k for s in segs for k in (s.video_key, s.gps_key)}
    drawn = select(SegmentFrame.blob_key).where(SegmentFrame.segment_id.in_(ids))
    keys |= set(session.scalars(drawn))
    session.execute(delete(SegmentFrame).where(SegmentFrame.segment_id.in_(ids)))
    for s in segs:
        s.status, s.updated_at = Status.DELETED, utcnow()
        s.error = "deleted with its contributor's data"
        s.device_id = s.recorded_at = s.idempotency_key = None
        s.video_key = s.gps_key = ""
        s.content_sha256 = f"deleted-{s.id}"  # the same video uploaded again is new
        s.min_lon = s.min_lat = s.max_lon = s.max_lat = s.path = None
    session.flush()
    blobs = sorted(k for k in keys if k)
    # Held in this same transaction, so that a deletion cut off before its blobs went (the
    # process died, the store was away) leaves holds that the sweep finishes later.
    session.add_all(BlobHold(holder=forget_holder(contributor_id), blob_key=k) for k in blobs)
    return Forgotten(len(ids), n_obs.rowcount or 0, n_lanes, sorted(cells), blobs, contributor_id)


def forget_holder(contributor_id: int) -> str:
    return f"forget:{contributor_id}"


def finish(forgotten: Forgotten, sessions: sessionmaker[Session], store: BlobStore, dispatcher):
    """After the commit: the blobs nothing else refers to or holds deleted, and the cells
    queued for fusion."""
    holder = forget_holder(forgotten.contributor_id)
    blob_refs.discard_all(sessions, store, forgotten.blobs, holder)
    for cell in forgotten.refuse_from:
        dispatcher.send(REFUSE_TASK, cell)


def delete_data(
    sessions: sessionmaker[Session], store: BlobStore, dispatcher, contributor_id: int
) -> Forgotten:
    """Everything of a contributor deleted (committed), then their blobs removed and the
    map cells they were in queued to be fused again."""
    with unit_of_work(sessions) as session:
        done = forget_contributor(session, contributor_id)
    finish(done, sessions, store, dispatcher)
    return done
