"""The published map as Mapbox Vector Tiles (layer ``lanes``, extent 4096, 64 units of buffer),
for MapLibre, deck.gl or QGIS. PostGIS encodes them itself (``ST_AsMVTGeom`` over
``ST_TileEnvelope``, then ``ST_AsMVT``); on SQLite the lanes the map's own box query finds
are clipped and encoded here with ``mapbox-vector-tile``. Only zoom 14 and closer: further out
a tile would hold a whole region's lanes, too small to draw."""

from __future__ import annotations

import mapbox_vector_tile
import numpy as np
from shapely.geometry import LineString, MultiLineString, box
from sqlalchemy import text
from sqlalchemy.orm import Session

from geometry.web_mercator import lonlat_from_mercator, mercator_from_lonlat, tile_bounds
from mapping_service.map.repository import BBox, all_lanes_in_bbox

MIN_ZOOM, MAX_ZOOM = 14, 22
EXTENT, BUFFER = 4096, 64
LAYER = "lanes"
TILE_PROPERTIES = (
    "id", "category", "n_observations", "n_contributors", "n_devices", "sigma_m", "confidence",
)  # fmt: skip

POSTGIS = f"""
WITH bounds AS (SELECT ST_TileEnvelope(:z, :x, :y) AS env),
rows AS (
  SELECT m.id AS fid, {", ".join("m." + p for p in TILE_PROPERTIES)},
         ST_AsMVTGeom(ST_Transform(m.geom, 3857), bounds.env, {EXTENT}, {BUFFER}, true) AS geom
  FROM map_lanes m, bounds
  WHERE m.published AND ST_Intersects(m.geom, ST_Transform(bounds.env, 4326))
)
SELECT ST_AsMVT(rows, '{LAYER}', {EXTENT}, 'geom', 'fid') FROM rows WHERE geom IS NOT NULL
"""


class TileOutOfRangeError(ValueError):
    def __init__(self, message: str, field: str):
        super().__init__(message)
        self.field = field  # the path parameter at fault: z, x or y


def check_tile(z: int, x: int, y: int) -> None:
    if not MIN_ZOOM <= z <= MAX_ZOOM:
        raise TileOutOfRangeError(
            f"tiles are served at zoom {MIN_ZOOM} to {MAX_ZOOM} (lanes are too small to draw "
            f"further out; use /map/lanes for a box)",
            "z",
        )
    for name, value in (("x", x), ("y", y)):
        if not 0 <= value < 2**z:
            raise TileOutOfRangeError(f"at zoom {z}, x and y run from 0 to {2**z - 1}", name)


def lanes_tile(session: Session, z: int, x: int, y: int) -> bytes:
    """The tile ``z/x/y`` of the published lanes (empty bytes where it holds none)."""
    check_tile(z, x, y)
    if session.get_bind().dialect.name == "postgresql":
        data = session.execute(text(POSTGIS), {"z": z, "x": x, "y": y}).scalar_one()
        return bytes(data or b"")
    return _encode_here(session, z, x, y)


def _lines_only(clipped):
    """The line parts of a clipped lane (a lane that only touches the box leaves points)."""
    parts = [g for g in getattr(clipped, "geoms", [clipped]) if isinstance(g, LineString)]
    parts = [g for g in parts if not g.is_empty and g.length > 0]
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else MultiLineString(parts)


def _encode_here(session: Session, z: int, x: int, y: int) -> bytes:
    bounds = tile_bounds(z, x, y)
    pad = (bounds[2] - bounds[0]) * BUFFER / EXTENT
    padded = (bounds[0] - pad, bounds[1] - pad, bounds[2] + pad, bounds[3] + pad)
    (lon0, lat0), (lon1, lat1) = lonlat_from_mercator(np.array([padded[:2], padded[2:]]))
    clip = box(*padded)
    features = []
    for lane in all_lanes_in_bbox(session, BBox(lon0, lat0, lon1, lat1)):
        c = np.asarray(lane["geometry"]["coordinates"], dtype=float)
        line = _lines_only(LineString(mercator_from_lonlat(c[:, 0], c[:, 1])).intersection(clip))
        if line is None:
            continue
        props = {k: lane["properties"][k] for k in TILE_PROPERTIES}
        props = {k: v for k, v in props.items() if v is not None}
        features.append({"geometry": line, "properties": props, "id": lane["id"]})
    if not features:
        return b""
    return mapbox_vector_tile.encode(
        [{"name": LAYER, "features": features}],
        default_options={"quantize_bounds": bounds, "extents": EXTENT},
    )
