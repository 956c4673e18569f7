"""The map stage: a segment's lanes fused into the map with every segment that overlaps it.
The whole overlapping area is fused afresh from its observations (``lane_fusion.fuse``, with
its order fixed by the data), so the map is the same whatever order the segments came in;
lanes seen by too few traversals or devices are kept as candidates, not published."""

from __future__ import annotations

import json

import numpy as np
from sqlalchemy.orm import Session

from geometry.geodesy import LocalENU
from mapping_service import fusion_repository as fusion_repo
from mapping_service import segment_repository as repo
from mapping_service.database import unit_of_work
from mapping_service.db_models import LaneObservation, MapLane, Segment, utcnow
from mapping_service.fusion_model import FrameLane, FusedLane, Traversal
from mapping_service.lane_fusion import fuse
from mapping_service.segment_service import Status
from mapping_service.settings import PIPELINE_VERSION, Settings
from mapping_service.worker_context import WorkerContext

#: How far a traversal's camera is trusted, by its calibration's verdict.
VERDICT_WEIGHT = {"calibrated": 1.0, "low_confidence": 0.5}
ANCHOR_DEG = 1e-3


def run_fusion(ctx: WorkerContext, segment_id: str) -> str:
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None:
            return "missing"
        if seg.status != Status.DETECTING:
            return seg.status
        fusion_repo.lock(s)
        refuse(s, [seg], ctx.settings)
        repo.set_status(s, segment_id, Status.MAPPED, seg.stage_total, seg.stage_total)
    return Status.MAPPED


def refuse_from(ctx: WorkerContext, segment_id: str) -> int:
    """Fuses again the area of a mapped segment (after others there were deleted); returns
    the lanes written, or -1 where the segment is no longer mapped."""
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None or seg.status != Status.MAPPED:
            return -1
        fusion_repo.lock(s)
        return refuse(s, [seg], ctx.settings)


def refuse(session: Session, seeds: list[Segment], settings: Settings, gone=()) -> int:
    """Fuses again the area of ``seeds`` (and of everything mapped that overlaps it); the
    lanes made from segments ``gone`` are dropped with it. Returns the lanes written."""
    area = fusion_repo.component(session, seeds, [Status.MAPPED])
    ids = [s.id for s in area]
    rows = fusion_repo.observations(session, ids, PIPELINE_VERSION)
    lanes = []
    if rows:
        enu = _anchor(area)
        result = fuse(_traversals(area, rows, fusion_repo.verdicts(session, ids), enu))
        lanes = [(_row(lane, enu, settings), list(lane.segment_ids)) for lane in result.lanes]
    fusion_repo.replace_lanes(session, ids + list(gone), lanes)
    return len(lanes)


def _anchor(area: list[Segment]) -> LocalENU:
    """A local frame at the area's centre, rounded so that it depends on the area only."""
    lat = np.mean([min(s.min_lat for s in area), max(s.max_lat for s in area)])
    lon = np.mean([min(s.min_lon for s in area), max(s.max_lon for s in area)])
    return LocalENU(round(lat / ANCHOR_DEG) * ANCHOR_DEG, round(lon / ANCHOR_DEG) * ANCHOR_DEG, 0.0)


def _traversals(area, rows: list[LaneObservation], verdicts, enu: LocalENU) -> list[Traversal]:
    by_segment: dict[str, list[FrameLane]] = {s.id: [] for s in area}
    coords = [np.asarray(json.loads(r.coordinates), dtype=float) for r in rows]
    flat = enu.enu_from_geodetic(*(np.concatenate(coords)[:, k] for k in (1, 0, 2)))
    start = 0
    for r, c in zip(rows, coords):
        pts = flat[start : start + len(c)]
        start += len(c)
        by_segment[r.segment_id].append(FrameLane(pts, r.category, r.confidence, r.frame_index))
    return [
        Traversal(
            segment_id=s.id,
            contributor_id=s.contributor_id,
            device_id=s.device_id or f"contributor-{s.contributor_id}",
            seen_at=s.recorded_at or s.created_at,
            weight=VERDICT_WEIGHT.get(verdicts.get(s.id, ""), 0.5),
            lanes=tuple(by_segment[s.id]),
        )
        for s in area
        if by_segment[s.id]
    ]


def _row(lane: FusedLane, enu: LocalENU, settings: Settings) -> MapLane:
    lat_lon_h = enu.geodetic_from_enu(lane.points)
    coords = [[round(lon, 7), round(lat, 7), round(h, 3)] for lat, lon, h in lat_lon_h.tolist()]
    published = (
        lane.n_observations >= settings.publish_min_traversals
        and lane.n_devices >= settings.publish_min_devices
    )
    return MapLane(
        category=lane.category,
        n_observations=lane.n_observations,
        n_detections=lane.n_detections,
        n_contributors=lane.n_contributors,
        n_devices=lane.n_devices,
        sigma_m=None if not np.isfinite(lane.sigma_m) else round(lane.sigma_m, 4),
        confidence=round(lane.confidence, 4),
        first_seen=lane.first_seen,
        last_seen=lane.last_seen,
        published=published,
        updated_at=utcnow(),
        coordinates=json.dumps(coords, separators=(",", ":")),
        min_lon=float(lat_lon_h[:, 1].min()),
        min_lat=float(lat_lon_h[:, 0].min()),
        max_lon=float(lat_lon_h[:, 1].max()),
        max_lat=float(lat_lon_h[:, 0].max()),
    )
