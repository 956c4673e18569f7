"""The map's bounding-box query, in each back end's own spatial index: PostGIS's GiST index
through ``ST_Intersects`` with ``ST_MakeEnvelope`` (SRID given, or the index is skipped), or
SQLite's R*Tree followed by an exact test of the stored boxes. Results come in id order after
a cursor, so pages never overlap."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import text
from sqlalchemy.orm import Session

COLUMNS = "m.id, m.category, m.n_observations, m.n_contributors, m.confidence, m.updated_at, "
COLUMNS += "m.coordinates"


@dataclass(frozen=True)
class BBox:
    min_lon: float
    min_lat: float
    max_lon: float
    max_lat: float


@dataclass(frozen=True)
class MapLaneRow:
    id: int
    category: int
    n_observations: int
    n_contributors: int
    confidence: float
    updated_at: datetime | str
    coordinates: str  # GeoJSON coordinate text, [[lon, lat, h], ...]


def _filters(category: int | None, min_observations: int) -> str:
    sql = " AND m.id > :after AND m.n_observations >= :min_obs"
    return sql + (" AND m.category = :category" if category is not None else "")


def lanes_in_bbox(
    session: Session,
    box: BBox,
    limit: int,
    after_id: int = 0,
    category: int | None = None,
    min_observations: int = 1,
) -> list[MapLaneRow]:
    """Up to ``limit`` map lanes touching ``box``, ids above ``after_id``, in id order."""
    params = {
        "a": box.min_lon,
        "b": box.min_lat,
        "c": box.max_lon,
        "d": box.max_lat,
        "after": after_id,
        "min_obs": min_observations,
        "category": category,
        "n": limit,
    }
    if session.get_bind().dialect.name == "postgresql":
        sql = (
            f"SELECT {COLUMNS} FROM map_lanes m "
            "WHERE ST_Intersects(m.geom, ST_MakeEnvelope(:a, :b, :c, :d, 4326))"
        )
    else:
        sql = (
            f"SELECT {COLUMNS} FROM map_lanes m WHERE m.id IN (SELECT id FROM map_lanes_rtree "
            "WHERE min_lon <= :c AND max_lon >= :a AND min_lat <= :d AND max_lat >= :b) "
            "AND m.min_lon <= :c AND m.max_lon >= :a AND m.min_lat <= :d AND m.max_lat >= :b"
        )
    sql += _filters(category, min_observations) + " ORDER BY m.id LIMIT :n"
    return [MapLaneRow(*r) for r in session.execute(text(sql), params)]
