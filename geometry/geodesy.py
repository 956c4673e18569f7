"""Geodesy: WGS84 geodetic <-> ECEF <-> a local ENU frame, through PROJ (pyproj).

Angles here are degrees (latitude, longitude) and heights are metres above the WGS84
ellipsoid; ECEF and ENU coordinates are metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import Transformer

_GEODETIC_TO_ECEF = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def ecef_from_geodetic(lat_deg, lon_deg, h) -> np.ndarray:
    """ECEF ``(N, 3)`` of WGS84 latitude, longitude (degrees) and ellipsoidal height (m)."""
    x, y, z = _GEODETIC_TO_ECEF.transform(np.asarray(lon_deg), np.asarray(lat_deg), np.asarray(h))
    return np.stack([np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(z)], axis=-1)


def geodetic_from_ecef(ecef: np.ndarray) -> np.ndarray:
    """``(N, 3)`` latitude, longitude (degrees) and ellipsoidal height (m) of ECEF points."""
    e = np.atleast_2d(np.asarray(ecef, dtype=float))
    lon, lat, h = _GEODETIC_TO_ECEF.transform(e[:, 0], e[:, 1], e[:, 2], direction="INVERSE")
    return np.stack([lat, lon, h], axis=-1)


@dataclass(frozen=True)
class LocalENU:
    """A local east-north-up frame whose origin is the geodetic point (lat, lon, h)."""

    lat_deg: float
    lon_deg: float
    h: float = 0.0
    _to_enu: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pipeline = (
            "+proj=pipeline +step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +ellps=WGS84 +lat_0={self.lat_deg!r} "
            f"+lon_0={self.lon_deg!r} +h_0={self.h!r}"
        )
        object.__setattr__(self, "_to_enu", Transformer.from_pipeline(pipeline))

    def enu_from_geodetic(self, lat_deg, lon_deg, h) -> np.ndarray:
        """ENU ``(N, 3)`` of geodetic points (degrees, metres)."""
        e, n, u = self._to_enu.transform(
            np.atleast_1d(np.asarray(lon_deg, dtype=float)),
            np.atleast_1d(np.asarray(lat_deg, dtype=float)),
            np.atleast_1d(np.asarray(h, dtype=float)),
        )
        return np.stack([e, n, u], axis=-1)

    def geodetic_from_enu(self, enu: np.ndarray) -> np.ndarray:
        """``(N, 3)`` latitude, longitude (degrees), height (m) of ENU points ``(N, 3)``."""
        p = np.atleast_2d(np.asarray(enu, dtype=float))
        lon, lat, h = self._to_enu.transform(p[:, 0], p[:, 1], p[:, 2], direction="INVERSE")
        return np.stack([lat, lon, h], axis=-1)

    def enu_from_ecef(self, ecef: np.ndarray) -> np.ndarray:
        """ENU ``(N, 3)`` of ECEF points ``(N, 3)``."""
        g = geodetic_from_ecef(ecef)
        return self.enu_from_geodetic(g[:, 0], g[:, 1], g[:, 2])

    def rotation_enu_from_ecef(self) -> np.ndarray:
        """The 3x3 rotation taking ECEF direction vectors to ENU at this frame's origin."""
        lat, lon = np.radians(self.lat_deg), np.radians(self.lon_deg)
        sl, cl, sp, cp = np.sin(lon), np.cos(lon), np.sin(lat), np.cos(lat)
        return np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])
