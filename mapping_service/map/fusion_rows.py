"""Between fusion's ENU dataclasses and the database's WGS84 rows: a segment's observations to
a ``Traversal``, its ``TraversalLine`` s to stored rows and back, and fused lanes to the map
lanes of the cell that owns them."""

from __future__ import annotations

import dataclasses
import json
from datetime import UTC, datetime

import numpy as np

from calibration.segment_calibration import Verdict
from fusion.cells import Cell
from fusion.types import FrameLane, FusedLane, Traversal, TraversalLine
from geometry.geodesy import LocalENU
from geometry.polyline import pieces_inside_box
from mapping_service.core.settings import Settings
from mapping_service.core.tables import (
    LaneObservation,
    MapLane,
    Segment,
    TraversalLineRow,
    utcnow,
)

#: How far a traversal's camera is trusted, by its calibration's verdict.
VERDICT_WEIGHT = {Verdict.CALIBRATED: 1.0, Verdict.LOW_CONFIDENCE: 0.5}
ANCHOR_DEG = 1e-3


def anchor(segments: list[Segment]) -> LocalENU:
    """A local frame at the segments' centre, rounded so that it depends on them only."""
    lat = np.mean([min(s.min_lat for s in segments), max(s.max_lat for s in segments)])
    lon = np.mean([min(s.min_lon for s in segments), max(s.max_lon for s in segments)])
    return LocalENU(round(lat / ANCHOR_DEG) * ANCHOR_DEG, round(lon / ANCHOR_DEG) * ANCHOR_DEG, 0.0)


def to_enu(enu: LocalENU, coordinates: str) -> np.ndarray:
    c = np.asarray(json.loads(coordinates), dtype=float)
    return enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2])


def to_geojson(enu: LocalENU, points: np.ndarray) -> tuple[str, np.ndarray]:
    """GeoJSON coordinate text (7 decimals: about 1 cm) and the ``(n, 3)`` lat, lon, h."""
    lat_lon_h = enu.geodetic_from_enu(points)
    coords = [[round(lon, 7), round(lat, 7), round(h, 3)] for lat, lon, h in lat_lon_h.tolist()]
    return json.dumps(coords, separators=(",", ":")), lat_lon_h


def traversal(seg: Segment, verdict: str | None) -> Traversal:
    """The segment as fusion sees it, without its detections (``with_lanes`` adds them)."""
    return Traversal(
        segment_id=seg.id,
        contributor_id=seg.contributor_id,
        device_id=seg.device_id or f"contributor-{seg.contributor_id}",
        seen_at=seg.recorded_at or seg.created_at,
        weight=VERDICT_WEIGHT.get(verdict or "", 0.5),
        lanes=(),
    )


def with_lanes(trav: Traversal, seg: Segment, rows: list[LaneObservation], enu) -> Traversal:
    """The traversal with its detections and its driven path, in ``enu``."""
    lanes = tuple(
        FrameLane(to_enu(enu, r.coordinates), r.category, r.confidence, r.frame_index) for r in rows
    )
    path = to_enu(enu, seg.path) if seg.path else None
    return dataclasses.replace(trav, lanes=lanes, path=path)


def line_rows(lines: list[TraversalLine], enu: LocalENU, version: str) -> list[TraversalLineRow]:
    out = []
    for k, ln in enumerate(lines):
        coords, _ = to_geojson(enu, ln.points)
        out.append(
            TraversalLineRow(
                segment_id=ln.segment_id,
                pipeline_version=version,
                line_index=k,
                category=ln.category,
                confidence=ln.confidence,
                n_detections=ln.n_detections,
                coordinates=coords,
                support=json.dumps(np.round(ln.support, 4).tolist()),
            )
        )
    return out


def line_of(row: TraversalLineRow, enu: LocalENU) -> TraversalLine:
    return TraversalLine(
        row.segment_id,
        to_enu(enu, row.coordinates),
        np.asarray(json.loads(row.support), dtype=float),
        row.category,
        row.confidence,
        row.n_detections,
    )


def _day(t: datetime) -> datetime:
    """A published time, to the day: when a lane was seen, not when someone drove past."""
    return t.astimezone(UTC).replace(hour=0, minute=0, second=0, microsecond=0)


def map_lanes(lane: FusedLane, enu: LocalENU, settings: Settings, cell: Cell) -> list[MapLane]:
    """The fused lane's pieces inside ``cell`` (which owns them) as map lane rows."""
    lat_lon_h = enu.geodetic_from_enu(lane.points)
    published = (
        lane.n_observations >= settings.publish_min_traversals
        and lane.n_devices >= settings.publish_min_devices
        and not lane.retired  # repainted or removed: kept, no longer served
    )
    out = []
    for piece in pieces_inside_box(lat_lon_h[:, [1, 0, 2]], cell.box()):
        coords = [[round(lon, 7), round(lat, 7), round(h, 3)] for lon, lat, h in piece.tolist()]
        out.append(
            MapLane(
                category=lane.category,
                n_observations=lane.n_observations,
                n_detections=lane.n_detections,
                n_contributors=lane.n_contributors,
                n_devices=lane.n_devices,
                sigma_m=round(lane.sigma_m, 4) if np.isfinite(lane.sigma_m) else None,
                confidence=round(lane.confidence, 4),
                first_seen=_day(lane.first_seen),
                last_seen=_day(lane.last_seen),
                published=published,
                updated_at=utcnow(),
                coordinates=json.dumps(coords, separators=(",", ":")),
                min_lon=float(piece[:, 0].min()),
                min_lat=float(piece[:, 1].min()),
                max_lon=float(piece[:, 0].max()),
                max_lat=float(piece[:, 1].max()),
                cell=cell.key,
            )
        )
    return out
