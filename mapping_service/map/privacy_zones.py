"""Privacy zones: circles around given points (a home, a depot) inside which nothing from a
trace is published. Fused lanes are cut at each zone's edge before they are stored, so the
map, its tiles and its exports never hold a point inside one. Configured as
``LANEMAP_PRIVACY_ZONES='[{"lat": 52.1, "lon": 5.1, "radius_m": 200}]'``; after a change, a
map cell's lanes follow at its next fusion."""

from __future__ import annotations

import dataclasses

import numpy as np

from fusion.types import FusedLane
from geometry.geodesy import LocalENU
from geometry.polyline import arc_length, pieces_outside_circles
from mapping_service.core.settings import PrivacyZone

#: Pieces of a lane left shorter than this by a zone are dropped, metres.
MIN_PIECE_M = 2.0


def outside_zones(
    lanes: list[FusedLane], enu: LocalENU, zones: list[PrivacyZone]
) -> list[FusedLane]:
    """Each lane's pieces outside every zone, as lanes of their own (``enu`` is the lanes'
    frame; its flat-earth error is far below a zone's size at the distances of one area)."""
    if not zones:
        return lanes
    centres = enu.enu_from_geodetic(
        np.array([z.lat for z in zones]), np.array([z.lon for z in zones]), np.zeros(len(zones))
    )[:, :2]
    radii = np.array([z.radius_m for z in zones])
    out = []
    for lane in lanes:
        for piece in pieces_outside_circles(lane.points, centres, radii):
            if arc_length(piece)[-1] >= MIN_PIECE_M:
                out.append(dataclasses.replace(lane, points=piece))
    return out
