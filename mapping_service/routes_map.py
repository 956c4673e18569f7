"""``/map/lanes``: the map by bounding box, as a GeoJSON FeatureCollection paged by a cursor."""

from __future__ import annotations

from urllib.parse import urlencode

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from mapping_service.api_auth import require_contributor
from mapping_service.api_errors import ApiError
from mapping_service.app import state
from mapping_service.map_repository import lanes_in_bbox
from mapping_service.map_service import (
    collection_json,
    parse_bbox,
    parse_cursor,
)
from mapping_service.schemas import ErrorBody, FeatureCollection

router = APIRouter(tags=["map"])
DEFAULT_LIMIT = 100


@router.get(
    "/map/lanes",
    response_model=FeatureCollection,
    responses={400: {"model": ErrorBody}, 401: {"model": ErrorBody}},
    summary="the lane map inside a box, GeoJSON (RFC 7946)",
    description="Lanes as LineStrings of [lon, lat, ellipsoidal height] with their category, "
    "number of observations and contributors, confidence and time of the last update. "
    "Pages of `limit` lanes; follow the `next` link for the rest.",
)
async def map_lanes(
    request: Request,
    bbox: str | None = Query(None, examples=["5.10,52.08,5.12,52.09"]),
    limit: int = Query(DEFAULT_LIMIT, ge=1),
    next: str | None = Query(None, description="the cursor of a previous page's next link"),
    category: int | None = Query(None, ge=0, le=21, description="an OpenLane category"),
    min_observations: int = Query(1, ge=1),
):
    st = state(request)
    box = parse_bbox(bbox, st.settings.max_bbox_area_deg2)
    if limit > st.settings.max_page_size:
        raise ApiError(400, f"limit is at most {st.settings.max_page_size}", "limit")
    after = parse_cursor(next)

    def page():  # the blocking part, in one trip to the thread pool
        with st.sessions() as session:
            if st.settings.map_requires_key:
                require_contributor(request, session)
            return lanes_in_bbox(session, box, limit + 1, after, category, min_observations)

    rows = await run_in_threadpool(page)
    links = []
    if len(rows) > limit:
        rows = rows[:limit]
        params = {k: v for k, v in request.query_params.items() if k != "next"}
        params["next"] = str(rows[-1].id)
        href = f"{request.url.path}?{urlencode(params)}"
        links.append({"rel": "next", "href": href, "type": "application/geo+json"})
    body = collection_json([r.geojson for r in rows], links)
    return Response(body.encode(), media_type="application/geo+json")
