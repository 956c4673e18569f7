"""The rules of accepting a segment and of reporting on it: one upload is one segment (the
same bytes or the same ``Idempotency-Key`` give back the same one), nothing is accepted that
does not decode or whose GPS does not cover it, and a rejected upload leaves no blob and no
row behind."""

from __future__ import annotations

import hashlib
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from mapping_service.api.upload_stream import ReceivedUpload
from mapping_service.core.blob_store import BlobStore
from mapping_service.core.settings import PIPELINE_VERSION
from mapping_service.core.tables import Segment
from mapping_service.segments import repository as repo
from mapping_service.segments.status import Status
from mapping_service.segments.upload_checks import (
    UploadRejectedError,
    VideoLimits,
    check_track,
    probe_video,
)


class IdempotencyConflictError(ValueError):
    """The ``Idempotency-Key`` was used before for a different upload."""


@dataclass(frozen=True)
class Accepted:
    segment: Segment
    duplicate: bool


def discard_blob(session: Session, store: BlobStore, key: str) -> None:
    """Removes a blob (of a refused upload, a replaced drawn frame) unless a segment holds
    the same bytes."""
    if not repo.blob_in_use(session, key):
        store.delete(key)


def _recorded_at(text: str | None) -> datetime | None:
    if not text:
        return None
    try:
        when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise UploadRejectedError(
            "recorded_at", f"{text!r} is not an ISO 8601 time, e.g. 2026-05-01T08:30:00Z"
        ) from None
    return when if when.tzinfo else when.replace(tzinfo=UTC)


def accept_upload(
    session: Session,
    store: BlobStore,
    contributor_id: int,
    upload: ReceivedUpload,
    idempotency_key: str | None,
    limits: VideoLimits | None = None,
) -> Accepted:
    """Checks an upload whose blobs are stored, and records it as a segment (not committed).
    Raises ``UploadRejectedError`` or ``IdempotencyConflictError`` after discarding the blobs."""
    try:
        return _accept(session, store, contributor_id, upload, idempotency_key, limits)
    except (UploadRejectedError, IdempotencyConflictError):
        session.rollback()
        for blob in upload.blobs.values():
            discard_blob(session, store, blob.key)
        raise


def _accept(session, store, contributor_id, upload, idempotency_key, limits) -> Accepted:
    for name in ("video", "gps"):
        if name not in upload.blobs:
            raise UploadRejectedError(name, "this part of the form is missing")
    video, gps = upload.blobs["video"], upload.blobs["gps"]
    content = hashlib.sha256(f"{video.sha256}:{gps.sha256}".encode()).hexdigest()
    if idempotency_key:
        earlier = repo.find_by_idempotency_key(session, contributor_id, idempotency_key)
        if earlier is not None:
            if earlier.content_sha256 != content:
                raise IdempotencyConflictError(
                    "this Idempotency-Key was used for a different upload; use a new key"
                )
            return Accepted(earlier, duplicate=True)
    earlier = repo.find_by_content(session, contributor_id, content)
    if earlier is not None:
        return Accepted(earlier, duplicate=True)
    recorded_at = _recorded_at(upload.fields.get("recorded_at"))
    info = probe_video(store.local_path(video.key), limits)
    check_track(store.local_path(gps.key), info, recorded_at)
    segment = Segment(
        id=uuid.uuid4().hex,
        contributor_id=contributor_id,
        device_id=upload.fields.get("device_id") or None,
        recorded_at=recorded_at,
        idempotency_key=idempotency_key or None,
        content_sha256=content,
        video_key=video.key,
        video_bytes=video.size,
        gps_key=gps.key,
        frames=info.frames,
        fps=info.fps,
        width=info.width,
        height=info.height,
        status=Status.UPLOADED,
        stage_done=0,
        stage_total=0,
        attempts=0,
        pipeline_version=PIPELINE_VERSION,
    )
    session.add(segment)
    try:
        session.flush()
    except IntegrityError:  # the same upload, accepted by a concurrent request meanwhile
        session.rollback()
        earlier = repo.find_by_content(session, contributor_id, content)
        if earlier is None:
            raise
        return Accepted(earlier, duplicate=True)
    return Accepted(segment, duplicate=False)
