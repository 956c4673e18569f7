"""The rules of reading the map: the box's syntax, order, range and area, the page size and
cursor, and the FeatureCollection around the Features the database wrote (RFC 7946: lon, lat,
height; WGS84; no ``crs`` member)."""

from __future__ import annotations

import json

from mapping_service.core.errors import ApiError
from mapping_service.map.repository import BBox

MAX_CURSOR = 2**63 - 1
BBOX_FORMAT = "bbox=min_lon,min_lat,max_lon,max_lat in degrees (WGS84), e.g. 5.10,52.08,5.12,52.09"


def parse_bbox(text: str | None, max_area_deg2: float) -> BBox:
    if not text:
        raise ApiError(400, f"the bbox parameter is required: {BBOX_FORMAT}", "bbox")
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ApiError(400, f"{text!r} is not four numbers: {BBOX_FORMAT}", "bbox") from None
    if len(values) != 4 or not all(abs(v) < float("inf") for v in values):
        raise ApiError(400, f"{text!r} is not four finite numbers: {BBOX_FORMAT}", "bbox")
    box = BBox(*values)
    if not (-180 <= box.min_lon <= 180 and -180 <= box.max_lon <= 180):
        raise ApiError(400, "longitudes must lie in [-180, 180]", "bbox")
    if not (-90 <= box.min_lat <= 90 and -90 <= box.max_lat <= 90):
        raise ApiError(400, "latitudes must lie in [-90, 90]", "bbox")
    if box.min_lat > box.max_lat:
        raise ApiError(
            400, "min_lat is above max_lat: the order is min_lon,min_lat,max_lon,max_lat", "bbox"
        )
    if box.min_lon > box.max_lon:
        raise ApiError(
            400, "min_lon is east of max_lon: the order is min_lon,min_lat,max_lon,max_lat (a box "
            "across the antimeridian must be sent as two boxes)", "bbox"
        )  # fmt: skip
    area = (box.max_lon - box.min_lon) * (box.max_lat - box.min_lat)
    if area > max_area_deg2:
        raise ApiError(
            400, f"the box covers {area:.4g} square degrees; at most {max_area_deg2} are allowed "
            "in one request: split it into smaller boxes", "bbox"
        )  # fmt: skip
    return box


def parse_cursor(text: str | None) -> int:
    if text is None:
        return 0
    # A lane id: a 64-bit integer at most (longer digit strings overflow the database's).
    if not (text.isascii() and text.isdigit()) or len(text) > 19 or int(text) > MAX_CURSOR:
        raise ApiError(400, "next must be the value of a previous page's next link", "next")
    return int(text)


def collection_json(features: list[str], links: list[dict] | None = None) -> str:
    head = '{"type":"FeatureCollection","features":[' + ",".join(features) + "]"
    extra = f',"numberReturned":{len(features)}'
    if links is not None:
        extra += ',"links":' + json.dumps(links)
    return head + extra + "}"
