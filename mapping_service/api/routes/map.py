"""``/map/lanes``: the map by bounding box, as a GeoJSON FeatureCollection paged by a cursor;
``/map/tiles/{z}/{x}/{y}.mvt``: the same lanes as vector tiles."""

from __future__ import annotations

from typing import Literal
from urllib.parse import urlencode

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import state
from mapping_service.api.responses import GeoJSONResponse
from mapping_service.api.schemas import FeatureCollection, MapExtent, error_responses
from mapping_service.contributors.keys import allows
from mapping_service.core.errors import ApiError
from mapping_service.map.repository import candidate_count, lanes_in_bbox, published_extent
from mapping_service.map.service import (
    collection_json,
    parse_bbox,
    parse_cursor,
)
from mapping_service.map.tiles import TileOutOfRangeError, lanes_tile

#: Far above any lane's count, and inside every database's integer.
MAX_OBSERVATIONS = 2**31 - 1
router = APIRouter(tags=["map"])
DEFAULT_LIMIT = 100
MVT = "application/vnd.mapbox-vector-tile"


@router.get(
    "/map/lanes",
    response_model=FeatureCollection,
    response_class=GeoJSONResponse,
    responses=error_responses(400, 401, 403, 422, 429),
    summary="the lane map inside a box, GeoJSON (RFC 7946)",
    description="Lanes as LineStrings of [lon, lat, ellipsoidal height] with their category, "
    "number of observations and contributors, confidence and time of the last update. "
    "Pages of `limit` lanes; follow the `next` link for the rest. `include=candidates` (with a "
    "key) adds the lanes not yet seen by enough traversals and devices to be published: an "
    "`admin` key's all of them, any other key's those made from its own segments.",
)
async def map_lanes(
    request: Request,
    bbox: str | None = Query(None, examples=["5.10,52.08,5.12,52.09"]),
    limit: int = Query(DEFAULT_LIMIT, ge=1),
    next: str | None = Query(None, description="the cursor of a previous page's next link"),
    category: int | None = Query(None, ge=0, le=21, description="an OpenLane category"),
    min_observations: int = Query(1, ge=1, le=MAX_OBSERVATIONS),
    include: Literal["candidates"] | None = Query(
        None, description="candidates: also the lanes waiting for publication"
    ),
):
    st = state(request)
    box = parse_bbox(bbox, st.settings.max_bbox_area_deg2)
    if limit > st.settings.max_page_size:
        raise ApiError(400, f"limit is at most {st.settings.max_page_size}", "limit")
    after = parse_cursor(next)

    def page():  # the blocking part, in one trip to the thread pool
        with st.sessions() as session:
            owner = None
            if include == "candidates":  # a contributor's own candidates, or an admin's all
                who = require_contributor(request, session, "read")
                owner = None if allows(who, "admin") else who.id
            elif st.settings.map_requires_key:
                require_contributor(request, session, "read")
            return lanes_in_bbox(
                session, box, limit + 1, after, category, min_observations,
                candidates=include == "candidates", owner=owner,
            )  # fmt: skip

    rows = await run_in_threadpool(page)
    links = []
    if len(rows) > limit:
        rows = rows[:limit]
        params = {k: v for k, v in request.query_params.items() if k != "next"}
        params["next"] = str(rows[-1].id)
        href = f"{request.url.path}?{urlencode(params)}"
        links.append({"rel": "next", "href": href, "type": "application/geo+json"})
    body = collection_json([r.geojson for r in rows], links)
    return GeoJSONResponse(body.encode())


@router.get(
    "/map/extent", response_model=MapExtent, responses=error_responses(401, 403, 429),
    summary="the box round every published lane (where a map view starts)",
)  # fmt: skip
async def map_extent(request: Request):
    st = state(request)

    def extent():
        with st.sessions() as session:
            if st.settings.map_requires_key:
                require_contributor(request, session, "read")
            return *published_extent(session), candidate_count(session)

    box, n, waiting = await run_in_threadpool(extent)
    bbox = None if box is None else [box.min_lon, box.min_lat, box.max_lon, box.max_lat]
    return MapExtent(
        bbox=bbox, lanes=n, candidates=waiting,
        publish_min_traversals=st.settings.publish_min_traversals,
        publish_min_devices=st.settings.publish_min_devices,
    )  # fmt: skip


@router.get(
    "/map/tiles/{z}/{x}/{y}.mvt",
    response_class=Response,
    responses={
        200: {"content": {MVT: {}}, "description": "the tile's published lanes"},
        204: {"description": "no published lane in the tile"},
        **error_responses(400, 401, 403, 422, 429),
    },
    summary="the published lanes as a Mapbox Vector Tile (zoom 14 to 22)",
    description="Layer `lanes`, extent 4096: each lane a LineString with its id, category, "
    "n_observations, n_contributors, n_devices, sigma_m and confidence. For MapLibre, deck.gl "
    "or QGIS: `.../map/tiles/{z}/{x}/{y}.mvt` as a vector tile source, maxzoom 22, minzoom 14.",
)
async def map_tile(request: Request, z: int, x: int, y: int):
    st = state(request)

    def tile():
        with st.sessions() as session:
            if st.settings.map_requires_key:
                require_contributor(request, session, "read")
            return lanes_tile(session, z, x, y)

    try:
        data = await run_in_threadpool(tile)
    except TileOutOfRangeError as err:
        raise ApiError(400, str(err), err.field) from None
    if not data:
        return Response(status_code=204)
    return Response(data, media_type=MVT)
