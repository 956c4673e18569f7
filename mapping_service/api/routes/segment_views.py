"""What the web page shows a contributor of their segments: the list (status, progress), one
segment's calibration picture, its drawn frames and its track. Like the raw uploads, these
are served to the segment's contributor and to ``admin`` keys only."""

from __future__ import annotations

import json

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from mapping_service.api.auth import require_contributor
from mapping_service.api.calibration_picture import picture
from mapping_service.api.deps import SessionDep, state
from mapping_service.api.responses import GeoJSONResponse
from mapping_service.api.routes.segments import ERRORS, own_segment, status_of
from mapping_service.api.schemas import (
    CalibrationPicture,
    FeatureCollection,
    SegmentFrameInfo,
    SegmentList,
)
from mapping_service.core.errors import ApiError
from mapping_service.segments import repository as repo

router = APIRouter(tags=["segments"])
MAX_PAGE = 200


@router.get(
    "/segments", response_model=SegmentList, responses=ERRORS,
    summary="your segments, newest first",
)  # fmt: skip
def my_segments(
    request: Request,
    session: SessionDep,
    limit: int = Query(50, ge=1, le=MAX_PAGE),
    offset: int = Query(0, ge=0, le=2**31 - 1),
):
    who = require_contributor(request, session)
    rows, total = repo.of_contributor(session, who.id, limit, offset)
    return SegmentList(segments=[status_of(s) for s in rows], total=total)


@router.get(
    "/segments/{segment_id}/calibration", response_model=CalibrationPicture, responses=ERRORS,
    summary="the calibration picture's data: each pair's r_z against f, the fit and its band",
)  # fmt: skip
def segment_calibration_picture(segment_id: str, request: Request, session: SessionDep):
    seg = own_segment(request, session, segment_id)
    cal = repo.calibration(session, segment_id)
    if cal is None:
        raise ApiError(
            409, f"the camera is not calibrated yet (status {seg.status})", "segment_id",
            status=seg.status,
        )  # fmt: skip
    return picture(seg.id, cal.result)


@router.get(
    "/segments/{segment_id}/track", response_model=FeatureCollection,
    response_class=GeoJSONResponse, responses=ERRORS,
    summary="where the vehicle drove, as the lane stage placed it (GeoJSON)",
)  # fmt: skip
def segment_track(segment_id: str, request: Request, session: SessionDep):
    seg = own_segment(request, session, segment_id)
    features = []
    if seg.path:
        coords = json.loads(seg.path)
        features.append(
            {"type": "Feature", "id": seg.id, "properties": {"segment_id": seg.id},
             "geometry": {"type": "LineString", "coordinates": coords}}
        )  # fmt: skip
    body = {"type": "FeatureCollection", "features": features}
    return GeoJSONResponse(json.dumps(body, separators=(",", ":")).encode())


@router.get(
    "/segments/{segment_id}/frames", response_model=list[SegmentFrameInfo], responses=ERRORS,
    summary="frames of the segment with the detected lanes drawn on them",
)  # fmt: skip
def segment_frames(segment_id: str, request: Request, session: SessionDep):
    seg = own_segment(request, session, segment_id)
    return [
        SegmentFrameInfo(
            frame_index=f.frame_index,
            t_s=round(f.t_s, 3),
            lanes=f.lanes,
            url=f"/segments/{seg.id}/frames/{f.frame_index}.jpg",
        )
        for f in repo.frames(session, seg.id)
    ]


@router.get(
    "/segments/{segment_id}/frames/{frame_index}.jpg", response_class=Response,
    responses={**ERRORS, 200: {"content": {"image/jpeg": {}}}},
    summary="one frame with its detected lanes drawn on it (JPEG)",
)  # fmt: skip
def segment_frame(segment_id: str, frame_index: int, request: Request, session: SessionDep):
    seg = own_segment(request, session, segment_id)
    st = state(request)
    # Picked from the segment's few rows, not queried: a path's integer may not fit the column.
    found = [f for f in repo.frames(session, seg.id) if f.frame_index == frame_index]
    if not found or not st.store.exists(found[0].blob_key):
        raise ApiError(404, f"no drawn frame {frame_index} of segment {seg.id}", "frame_index")
    data = st.store.local_path(found[0].blob_key).read_bytes()
    return Response(data, media_type="image/jpeg", headers={"Cache-Control": "private"})
