"""OGC API - Features (Part 1: Core, GeoJSON) at ``/ogc``: the published lanes as collection
``lanes`` for GIS tools (QGIS; GDAL: ``OAPIF:<root>/ogc``), by ``/map/lanes``'s query and cursor.
Every link is absolute (from the request's base URL): clients follow them as given."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import Any
from urllib.parse import urlencode

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel
from sqlalchemy import select

from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import state
from mapping_service.api.responses import GeoJSONResponse
from mapping_service.api.schemas import Feature, FeatureCollection, error_responses
from mapping_service.core.errors import ApiError
from mapping_service.core.tables import MapLane
from mapping_service.map.repository import BBox, lanes_in_bbox, published_extent
from mapping_service.map.service import collection_json, parse_bbox, parse_cursor

router = APIRouter(prefix="/ogc", tags=["ogc api features"])
CONFORMANCE = "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/"
CRS84 = "http://www.opengis.net/def/crs/OGC/1.3/CRS84"
JSON, GEOJSON = "application/json", "application/geo+json"
WORLD = BBox(-180.0, -90.0, 180.0, 90.0)  # no box: the whole map, page by page
OPENAPI = "application/vnd.oai.openapi+json;version=3.1"  # what FastAPI writes


class Link(BaseModel):
    href: str
    rel: str
    type: str
    title: str


class LandingPage(BaseModel):
    title: str
    description: str
    links: list[Link]


class Conformance(BaseModel):
    conformsTo: list[str]  # noqa: N815 (the standard's names)


class Collection(BaseModel):
    id: str
    title: str
    description: str
    itemType: str = "feature"  # noqa: N815
    extent: dict[str, Any] | None = None
    links: list[Link]


class Collections(BaseModel):
    links: list[Link]
    collections: list[Collection]


class Items(FeatureCollection):
    numberMatched: int | None = None  # noqa: N815
    timeStamp: str  # noqa: N815


def _link(href: str, rel: str, type_: str, title: str) -> dict:
    return {"href": href, "rel": rel, "type": type_, "title": title}


def _base(request: Request) -> str:
    return str(request.base_url).rstrip("/") + router.prefix


async def _read(request: Request, work):
    """``work(session)`` in the thread pool, after the key check where the map needs a key."""
    st = state(request)

    def run():
        with st.sessions() as session:
            if st.settings.map_requires_key:
                require_contributor(request, session, "read")
            return work(session)

    return await run_in_threadpool(run)


def _collection(base: str, box: BBox | None) -> Collection:
    here = f"{base}/collections/lanes"
    bbox = None if box is None else [box.min_lon, box.min_lat, box.max_lon, box.max_lat]
    extent = None if bbox is None else {"spatial": {"bbox": [bbox], "crs": CRS84}}
    return Collection(
        id="lanes", title="Lanes", extent=extent,
        description="The published lanes: LineStrings of lon, lat, ellipsoidal height (metres)",
        links=[_link(here, "self", JSON, "this collection"),
               _link(f"{here}/items", "items", GEOJSON, "the lanes")],
    )  # fmt: skip


@router.get("", response_model=LandingPage, summary="OGC API - Features: the landing page")
async def landing_page(request: Request):
    base, root = _base(request), str(request.base_url).rstrip("/")
    return LandingPage(
        title="LaneMap", description="The lane-level map as OGC API - Features",
        links=[_link(base, "self", JSON, "this document"),
               _link(f"{root}/openapi.json", "service-desc", OPENAPI, "the API definition"),
               _link(f"{root}/docs", "service-doc", "text/html", "the API documentation"),
               _link(f"{base}/conformance", "conformance", JSON, "the conformance classes"),
               _link(f"{base}/collections", "data", JSON, "the collections")],
    )  # fmt: skip


@router.get("/conformance", response_model=Conformance, summary="OGC API - Features: conformance")
async def conformance():
    return Conformance(conformsTo=[CONFORMANCE + c for c in ("core", "geojson", "oas30")])


@router.get(
    "/collections", response_model=Collections, response_model_exclude_none=True,
    responses=error_responses(401, 403, 429), summary="OGC API - Features: the collections",
)  # fmt: skip
async def collections(request: Request):
    box, _ = await _read(request, published_extent)
    base = _base(request)
    links = [_link(f"{base}/collections", "self", JSON, "the collections")]
    return Collections(links=links, collections=[_collection(base, box)])


@router.get(
    "/collections/lanes", response_model=Collection, response_model_exclude_none=True,
    responses=error_responses(401, 403, 429), summary="OGC API - Features: the lanes collection",
)  # fmt: skip
async def lanes_collection(request: Request):
    box, _ = await _read(request, published_extent)
    return _collection(_base(request), box)


@router.get(
    "/collections/lanes/items", response_model=Items, response_class=GeoJSONResponse,
    responses=error_responses(400, 401, 403, 422, 429),
    summary="OGC API - Features: the published lanes, GeoJSON, in pages",
    description="`/map/lanes`'s Features. Without `bbox`, every published lane (and its count, "
    "`numberMatched`); a box of any size, in pages (a `limit` above the page size gives that).",
)  # fmt: skip
async def items(
    request: Request,
    bbox: str | None = Query(None, examples=["5.10,52.08,5.12,52.09"], description="min lon,"
                             "min lat,max lon,max lat (CRS84), or six numbers with heights"),
    limit: int = Query(10, ge=1, description="at most the service's page size"),
    next: str | None = Query(None, description="the cursor of a previous page's next link"),
):  # fmt: skip
    if unknown := [n for n in request.query_params if n not in ("bbox", "limit", "next")]:
        raise ApiError(400, f"{unknown[0]!r} is not one of bbox, limit, next", unknown[0])
    if bbox is not None and len(parts := bbox.split(",")) == 6:  # a box with heights
        bbox = ",".join(parts[:2] + parts[3:5])
    box = None if bbox is None else parse_bbox(bbox, float("inf"))  # any size: paging bounds it
    limit = min(limit, state(request).settings.max_page_size)
    after = parse_cursor(next)

    def page(session):
        matched = None if box is not None else published_extent(session)[1]
        return lanes_in_bbox(session, box or WORLD, limit + 1, after), matched

    rows, matched = await _read(request, page)
    here = f"{_base(request)}/collections/lanes"
    links = [_link(str(request.url), "self", GEOJSON, "this page")]
    if len(rows) > limit:
        rows = rows[:limit]
        params = {k: v for k, v in request.query_params.items() if k != "next"}
        params["next"] = str(rows[-1].id)
        links.append(_link(f"{here}/items?{urlencode(params)}", "next", GEOJSON, "the next page"))
    links.append(_link(here, "collection", JSON, "the collection"))
    body = collection_json([r.geojson for r in rows], links)
    stamp = datetime.now(UTC).isoformat(timespec="seconds").replace("+00:00", "Z")
    extra = f',"timeStamp":"{stamp}"' + ("" if matched is None else f',"numberMatched":{matched}')
    return GeoJSONResponse((body[:-1] + extra + "}").encode())


@router.get(
    "/collections/lanes/items/{featureId}", response_model=Feature,
    response_class=GeoJSONResponse, responses=error_responses(401, 403, 404, 429),
    summary="OGC API - Features: one published lane, GeoJSON",
)  # fmt: skip
async def item(request: Request, featureId: str):
    def one(session):
        if not (featureId.isascii() and featureId.isdigit() and len(featureId) < 19):
            return None
        query = select(MapLane.feature).where(MapLane.id == int(featureId), MapLane.published)
        return session.execute(query).scalar_one_or_none()

    feature = await _read(request, one)
    if feature is None:
        raise ApiError(404, f"no published lane has the id {featureId!r}", "featureId")
    up = _link(f"{_base(request)}/collections/lanes", "collection", JSON, "the collection")
    links = json.dumps([_link(str(request.url), "self", GEOJSON, "this lane"), up])
    return GeoJSONResponse(f'{feature.rstrip()[:-1]},"links":{links}}}'.encode())
