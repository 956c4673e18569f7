"""The service as separate processes: the end-to-end path with the real networks (API and
two workers started as docker-compose starts them, a simulator segment uploaded over HTTP
and found through /map/lanes), and a worker killed with SIGKILL in the middle of a segment,
whose work is finished after a restart with no observation duplicated; and the stored lanes
against the world's true lines (a known failure, marked so: it must be fixed, not forgotten)."""

from __future__ import annotations

import json
import signal

import numpy as np
from scipy.spatial import cKDTree
from sqlalchemy import text

from geometry.geodesy import LocalENU
from mapping_service.core.database import make_engine
from tests.service.conftest import FAKE_DETECTOR
from tests.service.live import LiveEnvironment, map_a_segment, start_api, wait_for


def test_end_to_end_with_the_real_networks(live, town_drive):
    # One traversal publishes nothing by default; here one is enough to find it on the map.
    env = live(LANEMAP_PUBLISH_MIN_TRAVERSALS="1", LANEMAP_PUBLISH_MIN_DEVICES="1")
    client, seg_id = map_a_segment(env, town_drive, "e2e-cam")
    own = client.http.get(f"/segments/{seg_id}/lanes").json()["features"]
    assert own, "the real detector found no lane in the whole segment"
    track = [line.split(",") for line in (town_drive / "gps.csv").read_text().splitlines()[1:]]
    lats, lons = [float(r[1]) for r in track], [float(r[2]) for r in track]
    box = f"{min(lons) - 0.001},{min(lats) - 0.001},{max(lons) + 0.001},{max(lats) + 0.001}"
    found = client.http.get("/map/lanes", params={"bbox": box, "limit": 1000}).json()
    # Fused: each line followed through the frames that saw it is one lane.
    assert 0 < len(found["features"]) < len(own)
    client.close()


#: The stored lanes are checked this close to the car (m): further out the tiny detector and
#: the trajectory laid over the GPS are both metres off (benchmarks/map_quality.py).
NEAR_M = 20.0


def nearness_to_truth(features: list[dict], corner) -> tuple[float, float]:
    """The median distance (m) to the nearest true line of the stored lanes' points within
    ``NEAR_M`` of the car (its true position in the frame that saw them, from the simulator's
    poses), after the one shift within 4 m that best undoes the GPS receiver's bias; and the
    same for as many points strewn over the road (within 6 m of a true line) as near the same
    positions, shifted the same way: what a detector that learned nothing would score."""
    truth = json.loads((corner.parent.parent / "map.geojson").read_text())["features"]
    poses = json.loads((corner / "poses.json").read_text())["frames"]
    lon0, lat0 = features[0]["geometry"]["coordinates"][0][:2]
    enu = LocalENU(lat0, lon0, 0.0)

    def metres(lon_lat: np.ndarray) -> np.ndarray:  # east, north
        return enu.enu_from_geodetic(lon_lat[:, 1], lon_lat[:, 0], np.zeros(len(lon_lat)))[:, :2]

    ego = {p["frame"]: metres(np.array([[p["ego_lon"], p["ego_lat"]]]))[0] for p in poses}
    pts, cars = [], []
    for f in features:
        p = metres(np.array(f["geometry"]["coordinates"]))
        pts.append(p), cars.append(np.repeat(ego[f["properties"]["frame_index"]][None], len(p), 0))
    pts, cars = np.concatenate(pts), np.concatenate(cars)
    near = np.linalg.norm(pts - cars, axis=1) < NEAR_M
    pts, cars = pts[near], cars[near]
    lines = [metres(np.array(f["geometry"]["coordinates"])) for f in truth]
    tree = cKDTree(np.concatenate([_densify(line, 0.25) for line in lines]))
    rng = np.random.default_rng(0)
    angle, radius = (
        rng.uniform(0, 2 * np.pi, 8 * len(pts)),
        NEAR_M * np.sqrt(rng.random(8 * len(pts))),
    )
    strewn = np.repeat(cars, 8, 0) + np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
    strewn = strewn[tree.query(strewn)[0] < 6.0][: len(pts)]
    shifts = np.stack(np.meshgrid(*[np.arange(-4.0, 4.01, 0.25)] * 2), -1).reshape(-1, 2)

    def best(q: np.ndarray) -> float:
        return min(float(np.median(tree.query(q + d)[0])) for d in shifts)

    return best(pts), best(strewn)


def _densify(line: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1], step)
    return np.stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])], 1)


def test_the_stored_lanes_lie_near_the_worlds_lines(live, corner):
    # After the one shift that best undoes the GPS receiver's bias, the lanes stored within
    # 20 m of the car must lie clearly closer to the true lines than points strewn over the
    # road near the same places (what a detector that learned nothing would score).
    env = live()
    client, seg_id = map_a_segment(env, corner, "near-cam")
    own = client.http.get(f"/segments/{seg_id}/lanes").json()["features"]
    client.close()
    assert own, "the real detector found no lane in the whole segment"
    stored, baseline = nearness_to_truth(own, corner)
    assert stored < 0.6 * baseline, (stored, baseline)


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
    # No tracking (test_workers tests it): every detection is stored, an exact count.
    env = live(
        LANEMAP_LANE_DETECTOR_FACTORY=FAKE_DETECTOR, LANEMAP_FAKE_DETECT_S="0.4",
        LANEMAP_STUCK_AFTER_S="3", LANEMAP_LANE_TRACKING="0",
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
