"""The service as separate processes: the end-to-end path with the real networks (API and
two workers started as docker-compose starts them, a simulator segment uploaded over HTTP
and found through /map/lanes), and a worker killed with SIGKILL in the middle of a segment,
whose work is finished after a restart with no observation duplicated."""

from __future__ import annotations

import signal

from sqlalchemy import text

from mapping_service.core.database import make_engine
from tests.service.conftest import FAKE_DETECTOR
from tests.service.live import LiveEnvironment, map_a_segment, start_api, wait_for


def test_end_to_end_with_the_real_networks(live, corner):
    # One traversal publishes nothing by default; here one is enough to find it on the map.
    env = live(LANEMAP_PUBLISH_MIN_TRAVERSALS="1", LANEMAP_PUBLISH_MIN_DEVICES="1")
    client, seg_id = map_a_segment(env, corner, "e2e-cam")
    own = client.http.get(f"/segments/{seg_id}/lanes").json()["features"]
    assert own, "the real detector found no lane in the whole segment"
    track = [line.split(",") for line in (corner / "gps.csv").read_text().splitlines()[1:]]
    lats, lons = [float(r[1]) for r in track], [float(r[2]) for r in track]
    box = f"{min(lons) - 0.001},{min(lats) - 0.001},{max(lons) + 0.001},{max(lats) + 0.001}"
    found = client.http.get("/map/lanes", params={"bbox": box, "limit": 1000}).json()
    # Fused: each line followed through the frames that saw it is one lane.
    assert 0 < len(found["features"]) < len(own)
    client.close()


def _segment_row(env: LiveEnvironment, seg_id: str):
    eng = make_engine(env.database_url)
    with eng.connect() as c:
        row = c.execute(
            text("SELECT status, stage_done, stage_total FROM segments WHERE id = :i"),
            {"i": seg_id},
        ).one()
        counts = [
            c.execute(text(f"SELECT count(*) FROM {t}")).scalar_one()
            for t in ("lane_observations", "map_lanes")
        ]
    eng.dispose()
    return row, counts


def test_a_worker_killed_mid_segment_is_finished_after_restart_without_duplicates(live, corner):
    env = live(
        LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR, LANEMAP_FAKE_DETECT_S="0.4",
        LANEMAP_STUCK_AFTER_S="3",
    )  # fmt: skip
    env.run("migrate")
    client = start_api(env)
    worker = env.start("worker", "worker")
    seg_id = client.upload(corner / "video.mp4", corner / "gps.csv").json()["id"]

    def half_way():
        (status, done, total), _ = _segment_row(env, seg_id)
        return status == "detecting" and 0 < done < total

    wait_for(half_way, 300, "the lane stage to be under way")
    worker.send_signal(signal.SIGKILL)
    worker.wait(timeout=10)
    (status, _, _), (n_obs, _) = _segment_row(env, seg_id)
    assert status == "detecting" and n_obs == 0  # nothing half-written

    env.start("worker-again", "worker")
    final = client.wait(seg_id, timeout_s=300)
    assert final["status"] == "mapped", env.log("worker-again")
    _, (n_obs, n_map) = _segment_row(env, seg_id)
    assert n_obs == 2 * len(range(0, 60, 5))  # each detected frame's 2 lanes, once
    assert 0 < n_map < n_obs  # fused: lanes followed through the frames that saw them
    lanes = client.http.get(f"/segments/{seg_id}/lanes").json()["features"]
    keys = [(f["properties"]["frame_index"], f["properties"]["lane_index"]) for f in lanes]
    assert len(set(keys)) == len(keys) == n_obs
    assert final["attempts"] >= 2  # the lane stage, begun again
    client.close()
