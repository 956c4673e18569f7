"""Web Mercator (EPSG:3857) and its XYZ tiles, as map clients draw them: WGS84 longitude and
latitude to metres on the spherical Mercator plane, and a tile's bounds at zoom ``z``
(x from the antimeridian eastwards, y from the north edge southwards)."""

from __future__ import annotations

import numpy as np

EARTH_RADIUS_M = 6378137.0
#: Half the width of the square world on the Mercator plane (m).
HALF_WORLD_M = np.pi * EARTH_RADIUS_M
#: The latitude where the square world ends (deg).
MAX_LATITUDE = 85.0511287798066


def mercator_from_lonlat(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """``(N, 2)`` x, y metres of longitudes and latitudes in degrees."""
    lam = np.radians(np.asarray(lon, dtype=float))
    phi = np.radians(np.clip(np.asarray(lat, dtype=float), -MAX_LATITUDE, MAX_LATITUDE))
    return np.stack(
        [EARTH_RADIUS_M * lam, EARTH_RADIUS_M * np.log(np.tan(np.pi / 4 + phi / 2))], -1
    )


def lonlat_from_mercator(xy: np.ndarray) -> np.ndarray:
    """``(N, 2)`` longitude, latitude (deg) of Mercator metres."""
    xy = np.asarray(xy, dtype=float)
    lon = np.degrees(xy[..., 0] / EARTH_RADIUS_M)
    lat = np.degrees(2 * np.arctan(np.exp(xy[..., 1] / EARTH_RADIUS_M)) - np.pi / 2)
    return np.stack([lon, lat], -1)


def tile_bounds(z: int, x: int, y: int) -> tuple[float, float, float, float]:
    """``(min_x, min_y, max_x, max_y)`` Mercator metres of tile ``z/x/y``."""
    size = 2 * HALF_WORLD_M / 2**z
    min_x = -HALF_WORLD_M + x * size
    max_y = HALF_WORLD_M - y * size
    return min_x, max_y - size, min_x + size, max_y


def tile_of(lon: float, lat: float, z: int) -> tuple[int, int]:
    """The ``(x, y)`` of the tile at zoom ``z`` holding a point."""
    mx, my = mercator_from_lonlat(np.array([lon]), np.array([lat]))[0]
    size = 2 * HALF_WORLD_M / 2**z
    return int((mx + HALF_WORLD_M) // size), int((HALF_WORLD_M - my) // size)
