"""The map stage: a segment's lanes fused into the map with every segment that overlaps it.
The whole overlapping area is fused afresh from its observations (``lane_fusion.fuse``, with
its order fixed by the data), so the map is the same whatever order the segments came in;
lanes seen by too few traversals or devices are kept as candidates, not published. What
depends on one segment alone (its own lines) is computed once and stored."""

from __future__ import annotations

from sqlalchemy.orm import Session

from mapping_service import fusion_repository as fusion_repo
from mapping_service import fusion_rows as rows
from mapping_service import segment_repository as repo
from mapping_service.database import unit_of_work
from mapping_service.db_models import Segment
from mapping_service.fusion_model import FusionConfig
from mapping_service.lane_fusion import fuse
from mapping_service.segment_service import Status
from mapping_service.settings import PIPELINE_VERSION, Settings
from mapping_service.traversal_lines import traversal_lines
from mapping_service.worker_context import WorkerContext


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
    enu = rows.anchor(area) if area else None
    lines = {k: [rows.line_of(r, enu) for r in v] for k, v in _lines(session, area).items()}
    verdicts = fusion_repo.verdicts(session, ids)
    metas = [rows.traversal(s, verdicts.get(s.id), [], enu) for s in area if lines.get(s.id)]
    lanes = []
    if metas:
        result = fuse(metas, lines=lines)
        lanes = [(rows.map_lane(ln, enu, settings), list(ln.segment_ids)) for ln in result.lanes]
    fusion_repo.replace_lanes(session, ids + list(gone), lanes)
    return len(lanes)


def _lines(session: Session, area: list[Segment]):
    """Each segment's stored lines, computed (in the segment's own local frame) and stored
    first where it has none yet."""
    ids = [s.id for s in area]
    stored = fusion_repo.traversal_lines(session, ids, PIPELINE_VERSION)
    missing = [s for s in area if s.id not in stored]
    if missing:
        obs = fusion_repo.observations(session, [s.id for s in missing], PIPELINE_VERSION)
        verdicts = fusion_repo.verdicts(session, [s.id for s in missing])
        for seg in missing:
            own = [o for o in obs if o.segment_id == seg.id]
            if not own:
                continue
            enu = rows.anchor([seg])
            trav = rows.traversal(seg, verdicts.get(seg.id), own, enu)
            new = rows.line_rows(traversal_lines(trav, FusionConfig()), enu, PIPELINE_VERSION)
            session.add_all(new)
            stored[seg.id] = new
    return stored
