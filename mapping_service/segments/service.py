"""The rules of accepting a segment and of reporting on it: one upload is one segment (the
same bytes or the same ``Idempotency-Key`` give back the same one), nothing is accepted that
does not decode or whose GPS does not cover it, and a rejected upload leaves no blob and no
row behind."""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass, field
from datetime import UTC, datetime

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from mapping_service.core.blob_store import BlobStore, StoredBlob
from mapping_service.core.database import unit_of_work
from mapping_service.core.queue import CALIBRATE_TASK, Dispatcher
from mapping_service.core.settings import PIPELINE_VERSION
from mapping_service.core.tables import Segment
from mapping_service.segments import blob_refs, device_cameras
from mapping_service.segments import repository as repo
from mapping_service.segments.status import Status
from mapping_service.segments.upload_checks import (
    UploadRejectedError,
    VideoInfo,
    VideoLimits,
    check_text_field,
    check_track,
    probe_video,
)

log = logging.getLogger(__name__)


@dataclass
class ReceivedUpload:
    """An upload's parts as received: its blobs (stored, not yet referred to) and fields."""

    blobs: dict[str, StoredBlob] = field(default_factory=dict)
    fields: dict[str, str] = field(default_factory=dict)


class IdempotencyConflictError(ValueError):
    """The ``Idempotency-Key`` was used before for a different upload."""


@dataclass(frozen=True)
class Accepted:
    segment: Segment
    duplicate: bool


def _recorded_at(text: str | None) -> datetime | None:
    if not text:
        return None
    try:
        when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise UploadRejectedError(
            "recorded_at", f"{text!r} is not an ISO 8601 time, e.g. 2026-05-01T08:30:00Z"
        ) from None
    when = when if when.tzinfo else when.replace(tzinfo=UTC)
    try:
        return when.astimezone(UTC)
    except OverflowError:  # 0001-01-01T00:00:00+14:00 lies before the calendar's first day
        raise UploadRejectedError("recorded_at", f"{text!r} is outside the calendar") from None


@dataclass(frozen=True)
class CheckedUpload:
    video: StoredBlob
    gps: StoredBlob
    content_sha256: str  # of the video's and the track's hashes: one upload, one segment
    recorded_at: datetime | None
    info: VideoInfo


def check_upload(store: BlobStore, upload: ReceivedUpload, limits: VideoLimits | None):
    """Everything an upload must pass that needs no database: run before any transaction,
    so that probing a video or parsing a long track holds no lock."""
    for name in ("video", "gps"):
        if name not in upload.blobs:
            raise UploadRejectedError(name, "this part of the form is missing")
    video, gps = upload.blobs["video"], upload.blobs["gps"]
    if device := upload.fields.get("device_id"):  # the one rule for a device id
        try:
            device_cameras.check_device_id(device)
        except device_cameras.DeviceCameraError as err:
            raise UploadRejectedError("device_id", str(err)) from None
    check_text_field("recorded_at", upload.fields.get("recorded_at"))
    recorded_at = _recorded_at(upload.fields.get("recorded_at"))
    info = probe_video(store.local_path(video.key), limits)
    check_track(store.local_path(gps.key), info, recorded_at)
    content = hashlib.sha256(f"{video.sha256}:{gps.sha256}".encode()).hexdigest()
    return CheckedUpload(video, gps, content, recorded_at, info)


def accept_upload(
    sessions: sessionmaker[Session],
    store: BlobStore,
    contributor_id: int,
    upload: ReceivedUpload,
    idempotency_key: str | None,
    holder: str,
    limits: VideoLimits | None = None,
    dispatcher: Dispatcher | None = None,
) -> Accepted:
    """Checks an upload whose blobs ``holder`` holds, records it as a segment (committed, its
    holds released with it) and then queues a new one for calibration on ``dispatcher``. On
    any failure its blobs are discarded, each unless another segment or upload has the same
    bytes, and the error is raised."""
    try:
        checked = check_upload(store, upload, limits)
        with unit_of_work(sessions) as session:
            accepted = _record(session, contributor_id, upload, checked, idempotency_key, holder)
            blob_refs.release(session, holder)
    except BaseException:
        held = {b.key for b in upload.blobs.values()} | set(blob_refs.held_by(sessions, holder))
        blob_refs.discard_all(sessions, store, held, holder)
        raise
    if dispatcher is not None and not accepted.duplicate:
        try:
            dispatcher.send(CALIBRATE_TASK, accepted.segment.id)
        except Exception:  # kept all the same: the reconciler enqueues what waits too long
            log.exception("segment %s stored but not queued (the broker is away)", holder)
    return accepted


def _record(session, contributor_id, upload, checked: CheckedUpload, idempotency_key, segment_id):
    content = checked.content_sha256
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
    info = checked.info
    segment = Segment(
        id=segment_id,
        contributor_id=contributor_id,
        device_id=upload.fields.get("device_id") or None,
        recorded_at=checked.recorded_at,
        idempotency_key=idempotency_key or None,
        content_sha256=content,
        video_key=checked.video.key,
        video_bytes=checked.video.size,
        gps_key=checked.gps.key,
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
        with session.begin_nested():
            session.flush()
    except IntegrityError:  # the same upload or key, accepted by a concurrent request meanwhile
        earlier = repo.find_by_content(session, contributor_id, content)
        if earlier is None and idempotency_key:
            earlier = repo.find_by_idempotency_key(session, contributor_id, idempotency_key)
            if earlier is not None and earlier.content_sha256 != content:
                raise IdempotencyConflictError(
                    "this Idempotency-Key was used for a different upload; use a new key"
                ) from None
        if earlier is None:
            raise
        return Accepted(earlier, duplicate=True)
    return Accepted(segment, duplicate=False)
