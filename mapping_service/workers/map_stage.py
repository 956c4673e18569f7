"""The map stage: a segment's lanes fused into the map, cell by cell (``fusion.cells``). The
segment's own lines (``traversal_lines``, which depend on it alone) are made once from its
observations and stored; then each fixed cell it drove through is fused afresh from the
recent traversals near it (``fusion.fuse``, its order fixed by the data, so that a cell's
map is the same whatever order its segments came in) and the cell's lanes are swapped in one
transaction: readers see a cell before or after, never half written. An upload costs the
cells it touched, whatever the size of the map. Lanes seen by too few traversals or devices
are kept as candidates, not published. Each cell is read and written in two short
transactions around the computation (``refuse_cell``); a segment still detecting counts in
a cell once its lines are stored, so that two uploads fused at once both reach the cells
they share."""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass

import numpy as np
from sqlalchemy.orm import Session

from fusion.cells import MARGIN_DEG, Cell, cells_near, cut_lines, cut_path, latest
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

#: Times fusion reads and computes again when its cell changed before it could write.
ATTEMPTS = 3


class AreaChangedError(RuntimeError):
    """The cell kept changing under fusion (others were fusing in it): retried."""


@dataclass
class _CellRead:
    """What fusion read of a cell, as plain data (no rows attached to a session), in the
    cell's frame."""

    cell: Cell
    key: list[tuple[str, str]]  # (id, updated_at) of each segment in it
    traversals: list[Traversal]
    lines: dict[str, list[TraversalLine]]
    missing: list[tuple[Traversal, LocalENU]]  # mapped segments whose lines are still to be made


def _members(session: Session, cell: Cell) -> list[Segment]:
    """The segments fused in ``cell``: mapped ones near it, and those still detecting whose
    map stage stored their lines."""
    near = fusion_repo.near_box(session, cell.box(MARGIN_DEG), [Status.MAPPED, Status.DETECTING])
    ready = fusion_repo.with_lines(session, [s.id for s in near], PIPELINE_VERSION)
    return [s for s in near if s.status == Status.MAPPED or s.id in ready]


def _key(segments: list[Segment]) -> list[tuple[str, str]]:
    return [(s.id, s.updated_at.isoformat()) for s in segments]


def _read(session: Session, cell: Cell) -> _CellRead:
    segs = _members(session, cell)
    ids, enu = [s.id for s in segs], cell.enu()
    stored = fusion_repo.traversal_lines(session, ids, PIPELINE_VERSION)
    verdicts = fusion_repo.verdicts(session, ids)
    metas = {}
    for s in segs:
        trav = rows.traversal(s, verdicts.get(s.id))
        metas[s.id] = dataclasses.replace(trav, path=rows.to_enu(enu, s.path) if s.path else None)
    lines = {k: [rows.line_of(r, enu) for r in v] for k, v in stored.items()}
    todo = [s for s in segs if s.id not in stored]
    obs = fusion_repo.observations(session, [s.id for s in todo], PIPELINE_VERSION) if todo else []
    by_segment: dict[str, list] = {}
    for o in obs:
        by_segment.setdefault(o.segment_id, []).append(o)
    missing = []
    for seg in todo:
        if by_segment.get(seg.id):
            local = rows.anchor([seg])
            missing.append((rows.with_lanes(metas[seg.id], seg, by_segment[seg.id], local), local))
    return _CellRead(cell, _key(segs), list(metas.values()), lines, missing)


def _compute(read: _CellRead, settings: Settings):
    """The new traversal-line rows and the cell's map lanes (with their sources)."""
    cfg, cell, enu = FusionConfig(), read.cell, read.cell.enu()
    new_rows = []
    for trav, local in read.missing:
        made = rows.line_rows(traversal_lines(trav, cfg), local, PIPELINE_VERSION)
        new_rows += made
        read.lines[trav.segment_id] = [rows.line_of(r, enu) for r in made]
    box = cell.enu_box()
    cut = {k: cut_lines(v, box) for k, v in read.lines.items()}
    travs = latest([cut_path(t, box) for t in read.traversals if cut.get(t.segment_id)],
                   cfg.cell_traversals)  # fmt: skip
    lanes = []
    if travs:
        result = fuse(travs, cfg, lines={t.segment_id: cut[t.segment_id] for t in travs})
        for ln in outside_zones(result.lanes, enu, settings.privacy_zones):
            pieces = rows.map_lanes(ln, enu, settings, cell)
            lanes += [(row, list(ln.segment_ids)) for row in pieces]
    return new_rows, lanes


def _identities(old: list[tuple[int, str]], lanes, enu: LocalENU) -> dict[int, int]:
    """New lane index -> the id of the old lane of the cell it continues."""
    if not old or not lanes:
        return {}
    before = [rows.to_enu(enu, coords) for _, coords in old]
    after = [rows.to_enu(enu, lane.coordinates) for lane, _ in lanes]
    return {j: old[i][0] for j, i in enumerate(successors(before, after)) if i is not None}


def refuse_cell(ctx: WorkerContext, cell: Cell) -> int:
    """Fuses ``cell`` again: read in one short transaction, computed outside any (SQLite's
    write lock is not held while it runs), written in another after checking that the cell's
    segments are still what was read. Returns the lanes written."""
    for _ in range(ATTEMPTS):
        with unit_of_work(ctx.sessions) as s:
            read = _read(s, cell)
        new_rows, lanes = _compute(read, ctx.settings)
        with unit_of_work(ctx.sessions) as s:
            fusion_repo.lock(s)
            if _key(_members(s, cell)) != read.key:
                continue  # a segment there was fused or changed meanwhile: read again
            fusion_repo.store_traversal_lines(s, new_rows)
            old = fusion_repo.cell_lanes(s, cell.key)
            keep = _identities(fusion_repo.lane_geometries(s, old), lanes, cell.enu())
            fusion_repo.replace_lanes(s, old, lanes, keep)
        log.info("fused cell %s from %d segments into %d lanes", cell.key, len(read.key),
                 len(lanes))  # fmt: skip
        return len(lanes)
    raise AreaChangedError(f"cell {cell.key} kept changing while it was fused")


def _own_cells(ctx: WorkerContext, segment_id: str) -> list[Cell] | None:
    """The segment's lines made (once) and stored; the cells they come near. None where the
    segment is gone or not waiting for fusion."""
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None or seg.status != Status.DETECTING:
            return None
        stored = fusion_repo.traversal_lines(s, [segment_id], PIPELINE_VERSION).get(segment_id)
        trav = local = None
        if stored is None and seg.min_lon is not None:
            obs = fusion_repo.observations(s, [segment_id], PIPELINE_VERSION)
            verdict = fusion_repo.verdicts(s, [segment_id]).get(segment_id)
            local = rows.anchor([seg])
            trav = rows.with_lanes(rows.traversal(seg, verdict), seg, obs, local) if obs else None
    if stored is None:
        stored = []
        if trav is not None:
            stored = rows.line_rows(traversal_lines(trav, FusionConfig()), local, PIPELINE_VERSION)
        with unit_of_work(ctx.sessions) as s:
            seg = repo.get(s, segment_id)
            if seg is None or seg.status != Status.DETECTING:
                return None
            fusion_repo.store_traversal_lines(s, stored)
    if not stored:
        return []
    pts = np.concatenate([np.asarray(json.loads(r.coordinates)).reshape(-1, 3) for r in stored])
    return cells_near(pts[:, 0], pts[:, 1])


def run_fusion(ctx: WorkerContext, segment_id: str) -> str:
    """Fuses every cell the segment's lines came near, then marks it mapped."""
    cells = _own_cells(ctx, segment_id)
    for cell in cells or []:
        refuse_cell(ctx, cell)
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None:
            return "missing"
        if cells is None or seg.status != Status.DETECTING:
            return seg.status
        repo.set_status(s, seg.id, Status.MAPPED, seg.stage_total, seg.stage_total)
    return Status.MAPPED


def refuse(ctx: WorkerContext, cell_key: str) -> int:
    """Fuses the cell ``cell_key`` again (after data there was deleted); returns its lanes."""
    return refuse_cell(ctx, Cell.parse(cell_key))
