"""The map in fixed cells, through the database: a street across a cell's edge is fused by
both cells, whose lanes meet on the edge; an upload fuses only the cells it drove through
and leaves every other cell's lanes as they were; a deletion, or a segment that fails once
its lines counted, fuses again every cell it was in."""

from __future__ import annotations

import json

import numpy as np
from sqlalchemy import text

from fusion.cells import Cell
from geometry.geodesy import LocalENU
from mapping_service.workers import map_stage, tasks
from mapping_service.workers.map_stage import run_fusion
from tests.service.conftest import row_count
from tests.service.test_map_fusion import contributor, fleet, published, put

#: The test street starts 60 m west of lon 5.005 (the edge between cells 1000 and 1001) and
#: runs north-east across it.
ACROSS = LocalENU(52.0015, 5.0042, 40.0)
#: Another street, two cells further north.
FAR = LocalENU(52.0115, 5.0015, 40.0)


def _rows(service) -> list[tuple]:
    with service.sessions() as s:
        q = "SELECT id, cell, coordinates, updated_at FROM map_lanes ORDER BY id"
        return [tuple(r) for r in s.execute(text(q)).all()]


def test_a_street_across_a_cell_edge_is_two_cells_that_meet_on_it(service):
    me = contributor(service, service.key)
    for t in fleet(4, devices=2, seed=5):
        assert run_fusion(service.ctx, put(service, t, me, ACROSS)) == "mapped"
    rows = _rows(service)
    cells = {r[1] for r in rows}
    assert cells == {Cell(1000, 10400).key, Cell(1001, 10400).key}
    edge = Cell(1001, 10400).box()[0]
    for _, cell, coords, _ in rows:
        c = np.asarray(json.loads(coords))
        lon0, lat0, lon1, lat1 = Cell.parse(cell).box()
        assert np.all((c[:, 0] >= lon0) & (c[:, 0] <= lon1) & (c[:, 1] >= lat0) & (c[:, 1] <= lat1))
    # Each of the 7 lines is two lanes, one each side, that end and start at one point on
    # the edge (to the 1e-7 degrees coordinates are written with).
    lanes = [np.asarray(f["geometry"]["coordinates"]) for f in published(service)]
    assert len(lanes) == 14
    ends = [c[-1] if abs(c[-1, 0] - edge) < 1e-6 else c[0] for c in lanes]
    on_edge = sorted((p for p in ends if abs(p[0] - edge) < 1e-6), key=lambda p: p[1])
    assert len(on_edge) == 14
    for a, b in zip(on_edge[0::2], on_edge[1::2]):
        np.testing.assert_allclose(a[:2], b[:2], atol=2e-7)


def test_an_upload_fuses_only_the_cells_it_drove_through(service, monkeypatch):
    me = contributor(service, service.key)
    for t in fleet(3, devices=3, seed=6):
        run_fusion(service.ctx, put(service, t, me))
    before = _rows(service)
    assert len(before) == 7 and {r[1] for r in before} == {Cell(1000, 10400).key}
    fused, real = [], map_stage.refuse_cell
    monkeypatch.setattr(map_stage, "refuse_cell", lambda ctx, c: fused.append(c) or real(ctx, c))
    for t in fleet(3, devices=3, seed=7, prefix="far-"):
        run_fusion(service.ctx, put(service, t, me, FAR))
    assert set(fused) == {Cell(1000, 10402)}
    after = _rows(service)
    assert after[: len(before)] == before  # the first street's cell was not touched
    assert {r[1] for r in after[len(before) :]} == {Cell(1000, 10402).key}
    assert len(after) == 14


def test_deleting_a_contributor_fuses_again_every_cell_they_were_in(service):
    me, other = contributor(service, service.key), contributor(service, service.other_key)
    for t in fleet(3, devices=3, seed=8):
        run_fusion(service.ctx, put(service, t, me, ACROSS))
    for t in fleet(3, devices=3, seed=9, prefix="x-"):
        run_fusion(service.ctx, put(service, t, other, ACROSS))
    assert {f["properties"]["n_contributors"] for f in published(service)} == {2}
    service.queued("map")
    r = service.client.delete("/contributors/me/data", headers=service.auth())
    assert r.status_code == 202 and r.json()["refusing"] == 2
    queued = service.queued("map")
    cells = sorted(args[0] for _, args in queued)
    assert cells == [Cell(1000, 10400).key, Cell(1001, 10400).key]
    for cell in cells:
        map_stage.refuse(service.ctx, cell)
    after = published(service)
    assert len(after) == 14
    assert all(f["properties"]["n_contributors"] == 1 for f in after)


def test_a_segment_that_fails_in_fusion_leaves_its_cells(service):
    me = contributor(service, service.key)
    ids = [put(service, t, me) for t in fleet(4, devices=2, seed=10)]
    for seg_id in ids[:3]:
        run_fusion(service.ctx, seg_id)
    # The fourth's lines are stored (it counts in its cell from then on), then it fails.
    cells, _ = map_stage._own_cells(service.ctx, ids[3])
    map_stage.refuse_cell(service.ctx, cells[0])
    assert {f["properties"]["n_observations"] for f in published(service)} == {4}
    service.queued("map")
    assert tasks._fail(service.ctx, ids[3], "broken") == "failed"
    assert service.queued("map") == [("map.refuse_area", [c.key for c in cells])]
    map_stage.refuse(service.ctx, cells[0].key)
    assert {f["properties"]["n_observations"] for f in published(service)} == {3}
    assert row_count(service, "segment_cells") == 3
