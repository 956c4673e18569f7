"""The map stage: a segment's lanes fused into the map with every segment that overlaps it.
The whole overlapping area is fused afresh from its observations (``lane_fusion.fuse``, with
its order fixed by the data), so the map is the same whatever order the segments came in;
lanes seen by too few traversals or devices are kept as candidates, not published. What
depends on one segment alone (its own lines) is computed once and stored. The database is
read and written in two short transactions around the computation (``refuse``)."""

from __future__ import annotations

import logging
from dataclasses import dataclass

from sqlalchemy.orm import Session

from fusion.fuse import fuse
from fusion.lane_identity import successors
from fusion.traversal_lines import traversal_lines
from fusion.types import FusionConfig, Traversal, TraversalLine
from geometry.geodesy import LocalENU
from mapping_service.core.database import unit_of_work
from mapping_service.core.settings import PIPELINE_VERSION, Settings
from mapping_service.core.tables import Segment
from mapping_service.map import fusion_repository as fusion_repo
from mapping_service.map import fusion_rows as rows
from mapping_service.map.privacy_zones import outside_zones
from mapping_service.segments import repository as repo
from mapping_service.segments.status import Status
from mapping_service.workers.context import WorkerContext

log = logging.getLogger(__name__)

#: Times fusion reads and computes again when its area changed before it could write.
ATTEMPTS = 3


class AreaChangedError(RuntimeError):
    """The area kept changing under fusion (others were fusing next to it): retried."""


@dataclass
class _Area:
    """What fusion read of an area, as plain data (no rows attached to a session)."""

    key: list[tuple[str, str]]  # (id, updated_at) of each segment in it
    ids: list[str]
    enu: LocalENU | None
    traversals: list[Traversal]
    lines: dict[str, list[TraversalLine]]
    missing: list[tuple[Traversal, LocalENU]]  # segments whose lines are still to be made


def _key(area: list[Segment]) -> list[tuple[str, str]]:
    return [(s.id, s.updated_at.isoformat()) for s in area]


def _read(session: Session, seeds: list[Segment]) -> _Area:
    area = fusion_repo.component(session, seeds, [Status.MAPPED])
    ids = [s.id for s in area]
    enu = rows.anchor(area) if area else None
    stored = fusion_repo.traversal_lines(session, ids, PIPELINE_VERSION)
    verdicts = fusion_repo.verdicts(session, ids)
    lines = {k: [rows.line_of(r, enu) for r in v] for k, v in stored.items()}
    missing_ids = [i for i in ids if i not in stored]
    obs = fusion_repo.observations(session, missing_ids, PIPELINE_VERSION) if missing_ids else []
    metas = {s.id: rows.traversal(s, verdicts.get(s.id)) for s in area}
    by_segment: dict[str, list] = {}
    for o in obs:
        by_segment.setdefault(o.segment_id, []).append(o)
    missing = []
    for seg in area:
        own = by_segment.get(seg.id)
        if own:
            local = rows.anchor([seg])
            missing.append((rows.with_lanes(metas[seg.id], seg, own, local), local))
    return _Area(_key(area), ids, enu, list(metas.values()), lines, missing)


def _compute(area: _Area, settings: Settings):
    """The new traversal-line rows and the map lanes (with their sources) of the area."""
    new_rows = []
    for trav, local in area.missing:
        made = rows.line_rows(traversal_lines(trav, FusionConfig()), local, PIPELINE_VERSION)
        new_rows += made
        area.lines[trav.segment_id] = [rows.line_of(r, area.enu) for r in made]
    metas = [t for t in area.traversals if area.lines.get(t.segment_id)]
    lanes = []
    if metas:
        result = fuse(metas, lines=area.lines)
        kept = outside_zones(result.lanes, area.enu, settings.privacy_zones)
        lanes = [(rows.map_lane(ln, area.enu, settings), list(ln.segment_ids)) for ln in kept]
    return new_rows, lanes


def _identities(old: list[tuple[int, str]], lanes, enu: LocalENU | None) -> dict[int, int]:
    """New lane index -> the id of the old lane of the area it continues."""
    if not old or not lanes or enu is None:
        return {}
    before = [rows.to_enu(enu, coords) for _, coords in old]
    after = [rows.to_enu(enu, lane.coordinates) for lane, _ in lanes]
    return {j: old[i][0] for j, i in enumerate(successors(before, after)) if i is not None}


def refuse(ctx: WorkerContext, segment_id: str, statuses: tuple[str, ...], finish=None) -> int:
    """Fuses the area of a segment in one of ``statuses`` again: read in one short
    transaction, computed outside any (SQLite's write lock is not held while it runs),
    written in another after checking that the area is still what was read. ``finish(s,
    seg)`` runs in the writing transaction. Returns the lanes written, -1 where the segment
    is gone or no longer in ``statuses``."""
    for _ in range(ATTEMPTS):
        with unit_of_work(ctx.sessions) as s:
            seg = repo.get(s, segment_id)
            if seg is None or seg.status not in statuses:
                return -1
            area = _read(s, [seg])
        new_rows, lanes = _compute(area, ctx.settings)
        with unit_of_work(ctx.sessions) as s:
            fusion_repo.lock(s)
            seg = repo.get(s, segment_id)
            if seg is None or seg.status not in statuses:
                return -1
            if _key(fusion_repo.component(s, [seg], [Status.MAPPED])) != area.key:
                continue  # a neighbour was fused or changed meanwhile: read again
            fusion_repo.store_traversal_lines(s, new_rows)
            keep = _identities(fusion_repo.lane_geometries(s, area.ids), lanes, area.enu)
            fusion_repo.replace_lanes(s, area.ids, lanes, keep)
            if finish is not None:
                finish(s, seg)
        log.info("fused an area of %d segments into %d lanes", len(area.ids), len(lanes))
        return len(lanes)
    raise AreaChangedError(f"the area of segment {segment_id} kept changing while it was fused")


def run_fusion(ctx: WorkerContext, segment_id: str) -> str:
    def mapped(s: Session, seg: Segment) -> None:
        repo.set_status(s, seg.id, Status.MAPPED, seg.stage_total, seg.stage_total)

    if refuse(ctx, segment_id, (Status.DETECTING,), mapped) < 0:
        with unit_of_work(ctx.sessions) as s:
            seg = repo.get(s, segment_id)
            return "missing" if seg is None else seg.status
    return Status.MAPPED


def refuse_from(ctx: WorkerContext, segment_id: str) -> int:
    """Fuses again the area of a mapped segment (after others there were deleted); returns
    the lanes written, or -1 where the segment is no longer mapped."""
    return refuse(ctx, segment_id, (Status.MAPPED,))
