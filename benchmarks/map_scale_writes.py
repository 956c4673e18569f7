"""The database side of ``benchmarks/map_scale.py``: a simulated drive written as the lane worker
leaves a segment (its row, a calibration, its lane observations and driven path in WGS84,
status ``detecting`` with every frame done), and the published map read back in ENU."""

from __future__ import annotations

import json

import numpy as np
from sqlalchemy import select

from fusion.types import Traversal
from geometry.geodesy import LocalENU
from mapping_service.core.database import unit_of_work
from mapping_service.core.settings import PIPELINE_VERSION
from mapping_service.core.tables import Calibration, Contributor, LaneObservation, MapLane, Segment
from mapping_service.map.fusion_rows import to_geojson
from mapping_service.segments import repository as repo

DETECTED_FPS = 2.0


def write_segment(sessions, trav: Traversal, enu: LocalENU) -> None:
    """The traversal (ENU of ``enu``) as a segment waiting for fusion."""
    frames = 1 + max((ln.frame_index for ln in trav.lanes), default=0)
    with unit_of_work(sessions) as s:
        if s.get(Contributor, trav.contributor_id) is None:
            s.add(Contributor(id=trav.contributor_id, name=f"vehicle {trav.contributor_id}",
                              key_prefix=f"k{trav.contributor_id}", key_sha256="-"))  # fmt: skip
        s.add(Segment(
            id=trav.segment_id, contributor_id=trav.contributor_id, device_id=trav.device_id,
            recorded_at=trav.seen_at, content_sha256=trav.segment_id.ljust(64, "0"),
            video_key="-", video_bytes=0, gps_key="-", frames=frames, fps=DETECTED_FPS,
            width=480, height=320, status="detecting", stage_done=frames, stage_total=frames,
            pipeline_version=PIPELINE_VERSION,
        ))  # fmt: skip
        s.flush()
        s.add(Calibration(segment_id=trav.segment_id, pipeline_version=PIPELINE_VERSION,
                          verdict="calibrated", result={}))  # fmt: skip
        rows = []
        for j, lane in enumerate(trav.lanes):
            coords, lat_lon_h = to_geojson(enu, lane.points)
            geo = lat_lon_h[:, [1, 0, 2]]
            rows.append(LaneObservation(
                segment_id=trav.segment_id, pipeline_version=PIPELINE_VERSION,
                frame_index=lane.frame_index, lane_index=j, contributor_id=trav.contributor_id,
                device_id=trav.device_id, t_s=lane.frame_index / DETECTED_FPS,
                category=lane.category, confidence=lane.confidence, coordinates=coords,
                min_lon=float(geo[:, 0].min()), min_lat=float(geo[:, 1].min()),
                max_lon=float(geo[:, 0].max()), max_lat=float(geo[:, 1].max()),
            ))  # fmt: skip
        s.flush()
        repo.replace_observations(
            s, trav.segment_id, PIPELINE_VERSION, rows, to_geojson(enu, trav.path)[0]
        )


def published_lines(sessions, enu: LocalENU) -> tuple[list[np.ndarray], list[float]]:
    """Every published map lane, ``(n, 3)`` ENU of ``enu``, and its confidence."""
    with sessions() as s:
        found = s.execute(
            select(MapLane.coordinates, MapLane.confidence).where(MapLane.published)
        ).all()
    lines = []
    for coords, _ in found:
        c = np.asarray(json.loads(coords), dtype=float)
        lines.append(enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2]))
    return lines, [float(c) for _, c in found]
