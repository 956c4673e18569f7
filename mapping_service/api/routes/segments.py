"""``/segments``: upload a segment, follow it, read its camera and its lanes. Routes parse and
serialize; the rules are in ``segment_service``, the queries in ``segment_repository``."""

from __future__ import annotations

import asyncio
import logging
import uuid

from fastapi import APIRouter, Header, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from sqlalchemy.orm import Session

from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import ServiceState, SessionDep, state
from mapping_service.api.responses import GeoJSONResponse
from mapping_service.api.schemas import (
    FeatureCollection,
    Intrinsics,
    Progress,
    SegmentAccepted,
    SegmentStatus,
    error_responses,
)
from mapping_service.api.upload_stream import MAX_TEXT_BYTES, receive_upload
from mapping_service.contributors.keys import allows
from mapping_service.core.blob_store import BlobTooLargeError
from mapping_service.core.errors import ApiError
from mapping_service.map.service import collection_json
from mapping_service.segments import blob_refs
from mapping_service.segments import repository as repo
from mapping_service.segments.service import Accepted, ReceivedUpload, accept_upload
from mapping_service.segments.upload_checks import VideoLimits

log = logging.getLogger(__name__)
router = APIRouter(tags=["segments"])
ERRORS = error_responses(400, 401, 403, 404, 409, 413, 422, 429)
UPLOAD_ERRORS = {**ERRORS, **error_responses(507)}
MULTIPART_SLACK = 1024 * 1024  # headers and boundaries around the parts
#: The body the route reads itself (streamed, never whole in memory), as the schema shows it.
UPLOAD_BODY = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["video", "gps"],
                "properties": {
                    "video": {"type": "string", "format": "binary"},
                    "gps": {"type": "string", "format": "binary"},
                    "device_id": {"type": "string", "maxLength": MAX_TEXT_BYTES},
                    "recorded_at": {"type": "string", "format": "date-time"},
                },
            }
        }
    },
}


def _accept(
    st: ServiceState, contributor_id: int, upload: ReceivedUpload, key: str | None, holder: str
):
    limits = VideoLimits.of(st.settings)
    return accept_upload(
        st.sessions, st.store, contributor_id, upload, key, holder, limits, st.dispatcher
    )


def _uploader(st: ServiceState, request: Request) -> tuple[int, str]:
    """The uploading contributor's id and key prefix (what the quota is counted by)."""
    with st.sessions() as session:
        who = require_contributor(request, session)
        return who.id, who.key_prefix


async def _counted(body, limits, key_id: str, every: int = 4 * 1024 * 1024):
    """The body, its bytes counted against the key's daily quota as they arrive."""
    pending = 0
    async for chunk in body:
        pending += len(chunk)
        if pending >= every:
            await run_in_threadpool(limits.upload_bytes, key_id, pending)
            pending = 0
        yield chunk
    await run_in_threadpool(limits.upload_bytes, key_id, pending)


def _holds(st: ServiceState, holder: str):
    """The upload's hold on each blob it stores, and its discard of them if it fails."""

    def hold(key: str) -> None:
        blob_refs.hold(st.sessions, holder, key)

    def drop() -> None:  # everything the upload holds, each unless another needs it
        blob_refs.discard_all(st.sessions, st.store, blob_refs.held_by(st.sessions, holder), holder)

    return hold, drop


@router.post(
    "/segments", status_code=202, response_model=SegmentAccepted, responses=UPLOAD_ERRORS,
    summary="upload a dashcam video and its GPS track",
    description="multipart/form-data with the parts `video` (a video file), `gps` (GPX, CSV "
    "`t,lat,lon[,alt,speed,heading]`, NMEA 0183 RMC/GGA or GeoJSON with times) and optionally "
    "`device_id` and `recorded_at` (ISO 8601). The same upload twice, or the same "
    "`Idempotency-Key`, returns the same segment.",
    openapi_extra={"requestBody": UPLOAD_BODY},
)  # fmt: skip
async def upload_segment(
    request: Request, idempotency_key: str | None = Header(None, alias="Idempotency-Key")
):
    st = state(request)
    # Who is uploading, asked before the body is read, so a bad key costs no upload.
    contributor_id, key_id = await run_in_threadpool(_uploader, st, request)
    limits = {"video": st.settings.max_video_bytes, "gps": st.settings.max_gps_bytes}
    length = request.headers.get("content-length")
    if length and length.isdigit() and int(length) > sum(limits.values()) + MULTIPART_SLACK:
        raise BlobTooLargeError(sum(limits.values()))
    if idempotency_key is not None and not 0 < len(idempotency_key) <= 200:
        raise ApiError(400, "an Idempotency-Key has 1 to 200 characters", "Idempotency-Key")
    body = st.pacer.paced(request.stream())
    if length and length.isdigit():  # charged before reading: a spent quota costs no upload
        await run_in_threadpool(st.limits.upload_bytes, key_id, int(length))
    else:
        body = _counted(body, st.limits, key_id)
    holder = uuid.uuid4().hex  # the segment's id, if it is accepted
    hold, drop = _holds(st, holder)
    try:
        upload = await receive_upload(
            request.headers.get("content-type", ""), body, st.store, limits, hold
        )
    except BaseException:
        await asyncio.shield(run_in_threadpool(drop))
        raise
    accepted: Accepted = await run_in_threadpool(
        _accept, st, contributor_id, upload, idempotency_key, holder
    )
    seg = accepted.segment
    body = SegmentAccepted(
        id=seg.id, status=seg.status, status_url=f"/segments/{seg.id}",
        duplicate=accepted.duplicate,
    )  # fmt: skip
    return JSONResponse(body.model_dump(), status_code=202, headers={"Location": body.status_url})


def own_segment(request: Request, session: Session, segment_id: str):
    contributor = require_contributor(request, session)
    seg = repo.get(session, segment_id)
    mine = seg is not None and seg.contributor_id == contributor.id
    if not (mine or (seg is not None and allows(contributor, "admin"))):  # others' are hidden
        raise ApiError(404, f"no segment {segment_id} of yours", "segment_id")
    return seg


@router.get("/segments/{segment_id}", response_model=SegmentStatus, responses=ERRORS)
def segment_status(segment_id: str, request: Request, session: SessionDep):
    return status_of(own_segment(request, session, segment_id))


def status_of(seg) -> SegmentStatus:
    """What ``GET /segments/{id}`` (and each entry of ``GET /segments``) says of a segment."""
    return SegmentStatus(
        id=seg.id, status=seg.status, progress=Progress(done=seg.stage_done, total=seg.stage_total),
        device_id=seg.device_id, recorded_at=seg.recorded_at, frames=seg.frames, fps=seg.fps,
        width=seg.width, height=seg.height, duration_s=seg.frames / seg.fps,
        attempts=seg.attempts, error=seg.error, created_at=seg.created_at,
        updated_at=seg.updated_at,
    )  # fmt: skip


@router.get("/segments/{segment_id}/intrinsics", response_model=Intrinsics, responses=ERRORS)
def segment_intrinsics(segment_id: str, request: Request, session: SessionDep):
    seg = own_segment(request, session, segment_id)
    cal = repo.calibration(session, segment_id)
    if cal is None:
        why = f": {seg.error}" if seg.error else ""
        raise ApiError(
            409, f"the camera is not calibrated yet (status {seg.status}{why})", "segment_id",
            status=seg.status,
        )  # fmt: skip
    r = cal.result
    return Intrinsics(
        segment_id=seg.id, verdict=r["verdict"], camera_source=r.get("camera_source", "segment"),
        fx=r["fx"], fy=r["fy"], cx=r["cx"], cy=r["cy"], width=r["width"], height=r["height"],
        K=r["K"], r_z_min=r["rz_min"], frames_used=r["frames_used"],
        frames_total=r["frames_total"], camera_height_m=r.get("camera_height_m"),
        pitch_deg=r.get("pitch_deg"), roll_deg=r.get("roll_deg"), yaw_deg=r.get("yaw_deg"),
        focal_interval=r.get("focal_interval"), height_interval_m=r.get("height_interval_m"),
        pitch_interval_deg=r.get("pitch_interval_deg"),
        roll_interval_deg=r.get("roll_interval_deg"), reasons=r.get("reasons", []),
        pooled_segments=r.get("pooled_segments", 1),
        pitch_source=r.get("pitch_source", "road_plane"),
    )  # fmt: skip


@router.get(
    "/segments/{segment_id}/lanes", responses=ERRORS, response_model=FeatureCollection,
    response_class=GeoJSONResponse,
    summary="the segment's lane observations in WGS84 (GeoJSON)",
)  # fmt: skip
def segment_lanes(segment_id: str, request: Request, session: SessionDep):
    own_segment(request, session, segment_id)
    features = []
    for o in repo.observations(session, segment_id):
        props = (
            f'{{"frame_index":{o.frame_index},"lane_index":{o.lane_index},"t_s":{o.t_s:.3f},'
            f'"category":{o.category},"confidence":{o.confidence:.4f}}}'
        )
        features.append(
            f'{{"type":"Feature","id":{o.id},"geometry":{{"type":"LineString",'
            f'"coordinates":{o.coordinates}}},"properties":{props}}}'
        )
    return GeoJSONResponse(collection_json(features))


def _raw(segment_id: str, part: str, request: Request, session: Session) -> FileResponse:
    """Raw uploads go to the contributor who sent them and to ``admin`` keys only."""
    seg = own_segment(request, session, segment_id)
    st = state(request)
    key = seg.video_key if part == "video" else seg.gps_key
    if seg.status == "deleted" or not st.store.exists(key):
        raise ApiError(404, f"the segment's {part} has been deleted", "segment_id")
    media = "video/mp4" if part == "video" else "application/octet-stream"
    return FileResponse(st.store.local_path(key), media_type=media, filename=f"{seg.id}.{part}")


RAW_DOC = "served to the contributor who uploaded it and to operators' `admin` keys only"


@router.get(
    "/segments/{segment_id}/video", response_class=FileResponse, description=RAW_DOC,
    responses={**ERRORS, 200: {"content": {"video/mp4": {}}}}, summary="the uploaded video",
)  # fmt: skip
def segment_video(segment_id: str, request: Request, session: SessionDep):
    return _raw(segment_id, "video", request, session)


@router.get(
    "/segments/{segment_id}/gps", response_class=FileResponse, description=RAW_DOC,
    responses={**ERRORS, 200: {"content": {"application/octet-stream": {}}}},
    summary="the uploaded GPS file",
)  # fmt: skip
def segment_gps(segment_id: str, request: Request, session: SessionDep):
    return _raw(segment_id, "gps", request, session)
