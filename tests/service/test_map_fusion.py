"""Fusion through the database: segments' observations (as the lane worker writes them)
fused as each segment arrives; the published map is the same whatever the order, a lane
one device saw is not published, and deleting a contributor's data removes their lanes at
once and fuses their cells again from the others."""

from __future__ import annotations

import json

import numpy as np
from sqlalchemy import bindparam, text

from fusion.cells import Cell
from fusion.types import Traversal
from geometry.geodesy import LocalENU
from mapping_service.contributors.keys import contributor_for_key
from mapping_service.core.tables import Calibration, LaneObservation, Segment
from mapping_service.segments import repository as repo
from mapping_service.workers import map_stage as map_fusion_job
from mapping_service.workers.map_stage import refuse, run_fusion
from tests.fusion.world import traversal
from tests.service.conftest import blob_files, row_count

#: The test street lies inside one map cell (lon 5.000-5.005, lat 52.000-52.005), clear of
#: its margins.
ENU = LocalENU(52.0015, 5.0015, 40.0)
CELL = Cell(1000, 10400).key
BOX = "4.99,51.99,5.02,52.01"


def put(service, trav: Traversal, contributor_id: int, enu: LocalENU = ENU) -> str:
    """The segment, its blobs and its observations (``trav`` in ``enu``), as the lane stage
    leaves them (status detecting)."""
    video = service.ctx.store.put([f"video of {trav.segment_id}".encode()])
    gps = service.ctx.store.put([f"track of {trav.segment_id}".encode()])
    with service.sessions() as s:
        s.add(Segment(
            id=trav.segment_id, contributor_id=contributor_id, device_id=trav.device_id,
            recorded_at=trav.seen_at, content_sha256=trav.segment_id.ljust(64, "0"),
            video_key=video.key, video_bytes=video.size, gps_key=gps.key,
            frames=100, fps=10.0, width=480, height=320, status="detecting",
            stage_done=100, stage_total=100, pipeline_version="1",
        ))  # fmt: skip
        s.flush()
        s.add(Calibration(segment_id=trav.segment_id, pipeline_version="1",
                          verdict="calibrated", result={}))  # fmt: skip
        rows = []
        for j, lane in enumerate(trav.lanes):
            geo = enu.geodetic_from_enu(lane.points)[:, [1, 0, 2]]
            rows.append(LaneObservation(
                segment_id=trav.segment_id, pipeline_version="1", frame_index=lane.frame_index,
                lane_index=j, contributor_id=contributor_id, device_id=trav.device_id,
                t_s=lane.frame_index * 0.5, category=lane.category, confidence=lane.confidence,
                coordinates=json.dumps(np.round(geo, 8).tolist()),
                min_lon=float(geo[:, 0].min()), min_lat=float(geo[:, 1].min()),
                max_lon=float(geo[:, 0].max()), max_lat=float(geo[:, 1].max()),
            ))  # fmt: skip
        s.flush()
        path = enu.geodetic_from_enu(trav.path)[:, [1, 0, 2]]
        repo.replace_observations(s, trav.segment_id, "1", rows, json.dumps(path.tolist()))
        s.commit()
    return trav.segment_id


def fleet(n: int, devices: int, seed: int = 1, prefix: str = "") -> list[Traversal]:
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0.0, 1.2, (n, 2))
    offsets -= offsets.mean(0)
    return [
        traversal(f"{prefix}seg-{i:02d}", tuple(offsets[i]), rng,
                  device=f"{prefix}cam-{i % devices}", s_range=(20.0, 120.0))
        for i in range(n)
    ]  # fmt: skip


def published(service) -> list[dict]:
    r = service.client.get("/map/lanes", params={"bbox": BOX, "limit": 1000})
    assert r.status_code == 200, r.text
    return r.json()["features"]


def contributor(service, key: str) -> int:
    with service.sessions() as s:
        return contributor_for_key(s, key).id


def test_the_map_is_the_same_in_any_order_and_published_after_three(service):
    me = contributor(service, service.key)
    ids = [put(service, t, me) for t in fleet(4, devices=2)]
    maps = []
    for order in (ids, ids[::-1]):
        with service.sessions() as s:
            s.execute(text("DELETE FROM map_lane_sources"))
            s.execute(text("DELETE FROM map_lanes"))
            s.execute(text("DELETE FROM segment_cells"))  # each counts once it is fused
            s.execute(text("DELETE FROM traversal_lines"))
            s.execute(text("UPDATE segments SET status = 'detecting'"))
            s.commit()
        for k, seg_id in enumerate(order, 1):
            assert run_fusion(service.ctx, seg_id) == "mapped"
            if k < 3:
                assert published(service) == [] and row_count(service, "map_lanes") > 0
        maps.append(published(service))
    a, b = ([np.array(f["geometry"]["coordinates"]) for f in m] for m in maps)
    assert len(a) == len(b) == 7
    # Paired by where they start (lanes keep the ids of the first fusion that made them, so
    # the two orders list them differently; rounded keys would tie lanes metres apart).
    key = lambda c: (c[0][0], c[0][1])  # noqa: E731
    for ca, cb in zip(sorted(a, key=key), sorted(b, key=key)):
        assert ca.shape == cb.shape
        east = np.abs(ca[:, 0] - cb[:, 0]) * 111_320 * np.cos(np.radians(52.0))
        north = np.abs(ca[:, 1] - cb[:, 1]) * 111_320
        assert max(east.max(), north.max()) < 0.01  # metres
    props = maps[0][0]["properties"]
    assert props["n_observations"] == 4 and props["n_devices"] == 2
    assert props["n_contributors"] == 1 and props["sigma_m"] < 0.1


def test_lanes_one_device_saw_are_not_published(service):
    me = contributor(service, service.key)
    for t in fleet(3, devices=1):
        run_fusion(service.ctx, put(service, t, me))
    assert row_count(service, "map_lanes") == 7 and published(service) == []


def test_deleting_a_contributor_removes_their_lanes_and_fuses_again(service):
    me, other = contributor(service, service.key), contributor(service, service.other_key)
    mine = [put(service, t, me) for t in fleet(3, devices=3, seed=2)]
    theirs = [put(service, t, other) for t in fleet(3, devices=3, seed=3, prefix="x-")]
    for seg_id in mine + theirs:
        run_fusion(service.ctx, seg_id)
    before = published(service)
    assert len(before) == 7 and all(f["properties"]["n_contributors"] == 2 for f in before)
    assert row_count(service, "traversal_lines") > 0 and row_count(service, "calibrations") == 6
    service.queued("map")

    r = service.client.delete("/contributors/me/data", headers=service.auth())
    assert r.status_code == 202, r.text
    assert r.json() == {"segments": 3, "observations": r.json()["observations"],
                        "map_lanes": 7, "refusing": 1}  # fmt: skip
    assert r.json()["observations"] > 0
    assert published(service) == []  # gone at once, not when the area is fused again
    queued = service.queued("map")
    assert queued == [("map.refuse_area", [CELL])]
    assert refuse(service.ctx, CELL) == 7
    after = published(service)
    assert len(after) == 7
    assert all(f["properties"]["n_contributors"] == 1 for f in after)
    assert all(f["properties"]["n_observations"] == 3 for f in after)
    st = service.client.get(f"/segments/{mine[0]}", headers=service.auth()).json()
    assert st["status"] == "deleted" and st["device_id"] is None
    with service.sessions() as s:
        for table in ("lane_observations", "traversal_lines", "calibrations", "map_lane_sources"):
            left = s.execute(
                text(f"SELECT count(*) FROM {table} WHERE segment_id IN :ids").bindparams(
                    bindparam("ids", expanding=True)
                ),
                {"ids": mine},
            )
            assert left.scalar_one() == 0, table
        row = s.execute(text("SELECT path, min_lon, device_id FROM segments WHERE id = :i"),
                        {"i": mine[0]}).one()  # fmt: skip
    assert tuple(row) == (None, None, None)
    assert len(blob_files(service.settings)) == 2 * len(theirs)  # only theirs are left


def test_deleting_needs_a_key_and_nothing_is_fine(service):
    assert service.client.delete("/contributors/me/data").status_code == 401
    r = service.client.delete("/contributors/me/data", headers=service.auth())
    assert r.status_code == 202 and r.json()["segments"] == 0


def test_fusion_reads_again_when_its_area_changes_while_it_computes(service, monkeypatch):
    me = contributor(service, service.key)
    a, b = [put(service, t, me) for t in fleet(2, devices=2, seed=4)]
    seen, real = [], map_fusion_job._compute

    def compute(area, settings):
        seen.append([k for k, _ in area.key])
        if len(seen) == 1:  # meanwhile another worker starts fusing b, beside a
            assert map_fusion_job._own_cells(service.ctx, b) is not None
        return real(area, settings)

    monkeypatch.setattr(map_fusion_job, "_compute", compute)
    assert run_fusion(service.ctx, a) == "mapped"
    assert seen == [[a], [a, b]]
    with service.sessions() as s:
        sources = s.execute(text("SELECT DISTINCT segment_id FROM map_lane_sources")).scalars()
        assert sorted(sources) == [a, b]


def _lane_rows(service) -> list[tuple[int, str, str]]:
    with service.sessions() as s:
        rows = s.execute(text("SELECT id, coordinates, updated_at FROM map_lanes ORDER BY id"))
        return [(int(i), c, str(u)) for i, c, u in rows.all()]


def test_a_lane_keeps_its_id_when_its_area_is_fused_again(service):
    me = contributor(service, service.key)
    travs = fleet(4, devices=2, seed=4)
    for t in travs[:3]:
        run_fusion(service.ctx, put(service, t, me))
    before = _lane_rows(service)
    assert len(before) == 7
    # Fused again with nothing new: the same lanes, the same ids, nothing marked changed.
    assert refuse(service.ctx, CELL) == 7
    assert _lane_rows(service) == before
    # A fourth traversal moves every lane a little: each keeps its id, and says it changed.
    run_fusion(service.ctx, put(service, travs[3], me))
    after = _lane_rows(service)
    assert [r[0] for r in after] == [r[0] for r in before]
    assert all(a[1] != b[1] and a[2] >= b[2] for a, b in zip(after, before))
    assert {f["properties"]["n_observations"] for f in published(service)} == {4}
