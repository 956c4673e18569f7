"""The map's bounding-box query, in each back end's own spatial index: PostGIS's GiST index
through ``ST_Intersects`` with ``ST_MakeEnvelope`` (SRID given, or the index is skipped), or
SQLite's R*Tree followed by a test of the stored boxes (so SQLite may return a lane whose box,
not whose line, touches the query box). Results come in id order after a cursor, so pages
never overlap.

Each row comes back as its stored GeoJSON Feature text (RFC 7946: lon, lat, ellipsoidal
height), which the database writes whenever the row is written (migration 0002), so the API
only joins them."""

from __future__ import annotations

import json
from dataclasses import dataclass

from sqlalchemy import text
from sqlalchemy.orm import Session


@dataclass(frozen=True)
class BBox:
    min_lon: float
    min_lat: float
    max_lon: float
    max_lat: float


@dataclass(frozen=True)
class MapFeature:
    id: int
    geojson: str  # the whole Feature


def lanes_in_bbox(
    session: Session,
    box: BBox,
    limit: int,
    after_id: int = 0,
    category: int | None = None,
    min_observations: int = 1,
    candidates: bool = False,
    owner: int | None = None,
) -> list[MapFeature]:
    """Up to ``limit`` map lanes touching ``box``, ids above ``after_id``, in id order: the
    published ones, or with ``candidates`` every lane fusion has made (with ``owner`` too, only
    the candidates made from that contributor's segments)."""
    params = {
        "a": box.min_lon,
        "b": box.min_lat,
        "c": box.max_lon,
        "d": box.max_lat,
        "after": after_id,
        "min_obs": min_observations,
        "category": category,
        "n": limit,
        "owner": owner,
    }
    dialect = session.get_bind().dialect.name
    select = "SELECT m.id, m.feature FROM map_lanes m WHERE "
    if dialect == "postgresql":
        where = "ST_Intersects(m.geom, ST_MakeEnvelope(:a, :b, :c, :d, 4326))"
    else:
        where = (
            "m.id IN (SELECT id FROM map_lanes_rtree WHERE min_lon <= :c AND max_lon >= :a "
            "AND min_lat <= :d AND max_lat >= :b) AND m.min_lon <= :c AND m.max_lon >= :a "
            "AND m.min_lat <= :d AND m.max_lat >= :b"
        )
    where += " AND m.id > :after AND m.n_observations >= :min_obs"
    if not candidates:
        where += " AND m.published"
    elif owner is not None:
        where += (
            " AND (m.published OR m.id IN (SELECT s.map_lane_id FROM map_lane_sources s "
            "JOIN segments g ON g.id = s.segment_id WHERE g.contributor_id = :owner))"
        )
    if category is not None:
        where += " AND m.category = :category"
    sql = select + where + " ORDER BY m.id LIMIT :n"
    return [MapFeature(*r) for r in session.execute(text(sql), params)]


#: Rows fetched per query when a caller wants the whole box (exports, tiles).
PAGE = 1000


def all_lanes_in_bbox(session: Session, box: BBox, candidates: bool = False) -> list[dict]:
    """Every map lane touching ``box``, as parsed GeoJSON Features, page by page."""
    out, after = [], 0
    while True:
        rows = lanes_in_bbox(session, box, PAGE, after, candidates=candidates)
        out += [json.loads(r.geojson) for r in rows]
        if len(rows) < PAGE:
            return out
        after = rows[-1].id


def candidate_count(session: Session) -> int:
    """How many lanes fusion has made that are not (yet) published."""
    return int(session.scalar(text("SELECT count(*) FROM map_lanes WHERE NOT published")))


def published_extent(session: Session) -> tuple[BBox | None, int]:
    """The box round every published lane, and how many there are."""
    row = session.execute(
        text(
            "SELECT count(*), min(min_lon), min(min_lat), max(max_lon), max(max_lat) "
            "FROM map_lanes WHERE published"
        )
    ).one()
    n = int(row[0])
    return (BBox(*map(float, row[1:])) if n else None), n
