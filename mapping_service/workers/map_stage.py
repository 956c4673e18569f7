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

from fusion.cells import Cell, cells_near, cut_lines, cut_path, latest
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
    key: list[tuple[str, int]]  # each segment in it, with the first row id of its lines
    traversals: list[Traversal]
    lines: dict[str, list[TraversalLine]]


def _members(session: Session, cell: Cell) -> list[Segment]:
    """The segments fused in ``cell``: those mapped or still being fused whose stored lines
    come near it."""
    return fusion_repo.members(session, cell.key, [Status.MAPPED, Status.DETECTING])


def _key(session: Session, segments: list[Segment]) -> list[tuple[str, int]]:
    """What a cell's fusion depends on: its segments and their lines (not their status or
    ``updated_at``, which move as they are marked mapped or touched by the reconciler)."""
    lines = fusion_repo.lines_keys(session, [s.id for s in segments], PIPELINE_VERSION)
    return [(s.id, lines.get(s.id, 0)) for s in segments]


def _read(session: Session, cell: Cell) -> _CellRead:
    segs = _members(session, cell)
    enu, cfg = cell.enu(), FusionConfig()
    verdicts = fusion_repo.verdicts(session, [s.id for s in segs])
    metas = {s.id: rows.traversal(s, verdicts.get(s.id)) for s in segs}
    # Only the most recent are fused, so only theirs are read (``fusion.cells.latest``).
    chosen = {t.segment_id for t in latest(list(metas.values()), cfg.cell_traversals)}
    travs = [
        dataclasses.replace(metas[s.id], path=rows.to_enu(enu, s.path) if s.path else None)
        for s in segs
        if s.id in chosen
    ]
    stored = fusion_repo.traversal_lines(session, sorted(chosen), PIPELINE_VERSION)
    lines = {k: [rows.line_of(r, enu) for r in v] for k, v in stored.items()}
    return _CellRead(cell, _key(session, segs), travs, lines)


def _compute(read: _CellRead, settings: Settings) -> list:
    """The cell's map lanes, each with the segments it came from."""
    cfg, cell, enu = FusionConfig(), read.cell, read.cell.enu()
    box = cell.enu_box()
    cut = {k: cut_lines(v, box) for k, v in read.lines.items()}
    travs = [cut_path(t, box) for t in read.traversals if cut.get(t.segment_id)]
    lanes = []
    if travs:
        result = fuse(travs, cfg, lines={t.segment_id: cut[t.segment_id] for t in travs})
        for ln in outside_zones(result.lanes, enu, settings.privacy_zones):
            pieces = rows.map_lanes(ln, enu, settings, cell)
            lanes += [(row, list(ln.segment_ids)) for row in pieces]
    return lanes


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
    segments and their lines are still what was read. Returns the lanes written."""
    for _ in range(ATTEMPTS):
        with unit_of_work(ctx.sessions) as s:
            read = _read(s, cell)
        lanes = _compute(read, ctx.settings)
        with unit_of_work(ctx.sessions) as s:
            fusion_repo.lock(s)
            if _key(s, _members(s, cell)) != read.key:
                continue  # a segment came, went or changed its lines meanwhile: read again
            old = fusion_repo.cell_lanes(s, cell.key)
            keep = _identities(fusion_repo.lane_geometries(s, old), lanes, cell.enu())
            fusion_repo.replace_lanes(s, old, lanes, keep)
        log.info("fused cell %s from %d segments into %d lanes", cell.key, len(read.key),
                 len(lanes))  # fmt: skip
        return len(lanes)
    raise AreaChangedError(f"cell {cell.key} kept changing while it was fused")


def _waiting(s: Session, segment_id: str) -> Segment | None:
    """The segment, its row locked (and fusion's lock held), where it still waits for
    fusion; None where it is gone or has moved on (deleted, failed, mapped)."""
    fusion_repo.lock(s)
    seg = repo.get(s, segment_id, lock=True)
    return seg if seg is not None and seg.status == Status.DETECTING else None


def _own_cells(ctx: WorkerContext, segment_id: str) -> tuple[list[Cell], int] | None:
    """The segment's lines made (once, stored) and the cells they come near (stored with
    them); returns those cells and the first row id of its lines (0: it has none). None
    where the segment is gone or not waiting for fusion."""
    made, trav = None, None
    with unit_of_work(ctx.sessions) as s:
        seg = repo.get(s, segment_id)
        if seg is None or seg.status != Status.DETECTING:
            return None
        stored = fusion_repo.traversal_lines(s, [segment_id], PIPELINE_VERSION).get(segment_id)
        coords = [r.coordinates for r in stored or []]
        if stored is None and seg.min_lon is not None:
            obs = fusion_repo.observations(s, [segment_id], PIPELINE_VERSION)
            verdict = fusion_repo.verdicts(s, [segment_id]).get(segment_id)
            local = rows.anchor([seg])
            trav = rows.with_lanes(rows.traversal(seg, verdict), seg, obs, local) if obs else None
    if stored is None:
        made = []
        if trav is not None:
            made = rows.line_rows(traversal_lines(trav, FusionConfig()), local, PIPELINE_VERSION)
        coords = [r.coordinates for r in made]
    cells = []
    if coords:
        pts = np.concatenate([np.asarray(json.loads(c)).reshape(-1, 3) for c in coords])
        cells = cells_near(pts[:, 0], pts[:, 1])
    with unit_of_work(ctx.sessions) as s:
        if _waiting(s, segment_id) is None:
            return None
        if made is not None:
            fusion_repo.store_lines(s, segment_id, made, [c.key for c in cells])
        else:
            fusion_repo.store_cells(s, segment_id, [c.key for c in cells])
        first = fusion_repo.lines_keys(s, [segment_id], PIPELINE_VERSION).get(segment_id, 0)
    return cells, first


def run_fusion(ctx: WorkerContext, segment_id: str) -> str:
    """Fuses every cell the segment's lines came near, then marks it mapped (unless it moved
    on meanwhile, or its lines were made anew by a later run: that run maps it)."""
    own = _own_cells(ctx, segment_id)
    for cell in own[0] if own else []:
        refuse_cell(ctx, cell)
    with unit_of_work(ctx.sessions) as s:
        seg = _waiting(s, segment_id)
        if seg is None or own is None:
            seg = repo.get(s, segment_id)
            return "missing" if seg is None else seg.status
        if fusion_repo.lines_keys(s, [segment_id], PIPELINE_VERSION).get(segment_id, 0) != own[1]:
            return seg.status
        repo.set_status(s, seg.id, Status.MAPPED, seg.stage_total, seg.stage_total)
    return Status.MAPPED


def refuse(ctx: WorkerContext, cell_key: str) -> int:
    """Fuses the cell ``cell_key`` again (after data there was deleted); returns its lanes."""
    return refuse_cell(ctx, Cell.parse(cell_key))
