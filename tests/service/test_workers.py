"""The worker stages on a real segment (the shipped camera networks; the lane detector is
the fake behind ``model.inference``'s protocol): each stage moves the status on and queues the
next, a rerun replaces instead of adding, too little turning is its own final status, faults
become retries and then a failure with its reason, and stuck segments are re-enqueued."""

from __future__ import annotations

import json
from datetime import timedelta

import numpy as np
import pytest

from geometry.frame_pairs import BASELINE_LINKS
from mapping_service.core.tables import utcnow
from mapping_service.segments import repository as repo
from mapping_service.workers.calibration_stage import run_calibration
from mapping_service.workers.lane_stage import run_lanes
from mapping_service.workers.map_stage import run_fusion
from mapping_service.workers.tasks import reconcile, run_stage
from model.inference import read_frames
from sim.video import VideoWriter
from tests.service.conftest import row_count
from tests.service.test_api_upload import post


def upload(service, folder, **fields) -> str:
    r = post(
        service, (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes(), **fields
    )
    assert r.status_code == 202, r.text
    return r.json()["id"]


def status(service, seg_id) -> dict:
    return service.client.get(f"/segments/{seg_id}", headers=service.auth()).json()


@pytest.fixture
def calibrated(service, corner):
    seg_id = upload(service, corner, device_id="cam-A")
    service.queued("calibration")
    assert run_calibration(service.ctx, seg_id) == "calibrated"
    return seg_id


def test_a_segment_goes_from_upload_to_the_map(service, calibrated):
    seg_id = calibrated
    st = status(service, seg_id)
    assert st["status"] == "calibrated" and st["progress"] == {"done": 60, "total": 60}
    assert service.queued("lanes") == [("lanes.detect_segment", [seg_id])]
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    assert cam["verdict"] in ("calibrated", "low_confidence") and cam["camera_source"] == "segment"
    assert 0.5 * cam["width"] < cam["fx"] < 2 * cam["width"] and cam["K"][0][0] == cam["fx"]
    # 60 frames at 10 fps: the focal pairs span 1 to 15 links of the 59-link chain
    assert cam["frames_total"] == sum(60 - m for m in BASELINE_LINKS)
    assert cam["frames_used"] > 0 and cam["r_z_min"] == 0.03
    assert 1.0 < cam["camera_height_m"] < 2.5
    lo, hi = cam["focal_interval"]
    assert lo <= cam["fx"] <= hi
    assert (cam["verdict"] == "calibrated") == (cam["reasons"] == [])

    assert run_lanes(service.ctx, seg_id) == "detecting"
    assert service.queued("map") == [("map.fuse_area", [seg_id])]
    n = row_count(service, "lane_observations")
    detected = len(range(0, 60, 5))  # 10 fps, 2 detected frames per second
    assert n == 2 * detected and service.ctx.detector().calls == detected
    assert run_fusion(service.ctx, seg_id) == "mapped"
    # Frames that agree are joined into one lane (the fake's lines are straight in every
    # frame, so through the corner successive frames disagree): fewer lanes than detections,
    # and candidates only, since one traversal by one device publishes nothing.
    assert 0 < row_count(service, "map_lanes") < n
    assert status(service, seg_id)["status"] == "mapped"

    lanes = service.client.get(f"/segments/{seg_id}/lanes", headers=service.auth()).json()
    assert len(lanes["features"]) == n
    lon, lat, _ = lanes["features"][0]["geometry"]["coordinates"][0]
    box = f"{lon - 0.002},{lat - 0.002},{lon + 0.002},{lat + 0.002}"
    found = service.client.get("/map/lanes", params={"bbox": box, "limit": 1000}).json()["features"]
    assert found == []


def test_a_devices_later_segment_pools_the_pairs_of_its_earlier_ones(
    service, calibrated, corner, tmp_path
):
    def camera(seg_id):
        return service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()

    # The same dashcam drives again: the corner's first 5 s, written anew (another video).
    frames, fps = read_frames(corner / "video.mp4")
    with VideoWriter(tmp_path / "video.mp4", frames.shape[2], frames.shape[1], fps) as out:
        for frame in frames[:50]:
            out.write(frame)
    (tmp_path / "gps.csv").write_bytes((corner / "gps.csv").read_bytes())
    first = camera(calibrated)
    later = upload(service, tmp_path, device_id="cam-A")
    assert later != calibrated and run_calibration(service.ctx, later) == "calibrated"
    second = camera(later)
    assert (first["pooled_segments"], second["pooled_segments"]) == (1, 2)
    own = sum(50 - m for m in BASELINE_LINKS)
    assert second["frames_total"] == first["frames_total"] + own
    # (That the interval narrows with independent drives is tested on the fit itself, in
    # tests/calibration/test_focal_uncertainty.py; these two drives share their corner.)
    lo, hi = second["focal_interval"]
    assert lo <= second["fx"] <= hi and abs(second["fx"] - first["fx"]) < 0.05 * first["fx"]
    # Each segment keeps its own pairs, so that a third pools each drive once.
    with service.sessions() as s:
        assert len(repo.calibration(s, later).result["pairs"]["rz"]) == own


def test_the_lane_worker_tracks_each_lane_through_the_frames(service, simulated):
    # A country drive with the device's true camera (the simulator's file): the fake
    # detector's two straight 30 m lines, fixed in the ego frame, only agree from frame to
    # frame where the road runs straight (round the corner fixture they swing by metres).
    folder = simulated.folders[0]
    headers = {**service.auth(), "Content-Type": "application/json"}
    body = (folder / "calibration.json").read_bytes()
    assert service.client.put("/devices/cam-T/camera", content=body, headers=headers).is_success
    calibrated = upload(service, folder, device_id="cam-T")
    assert run_calibration(service.ctx, calibrated) == "calibrated"

    def stored():
        obs = repo.observations(service.sessions(), calibrated)
        return {(o.frame_index, o.lane_index): np.array(json.loads(o.coordinates)) for o in obs}

    service.ctx.settings.lane_tracking = False
    run_lanes(service.ctx, calibrated)
    each = stored()
    detected = len(range(0, simulated.request.frames, 5))
    assert len(each) == 2 * detected  # every frame's two lines, as detected
    with service.sessions() as s:
        repo.set_status(s, calibrated, "detecting")
        s.commit()
    service.ctx.settings.lane_tracking = True
    run_lanes(service.ctx, calibrated)
    tracked = stored()
    assert 0 < len(tracked) <= len(each)
    frames = {f for f, _ in each}
    assert {f for f, _ in tracked} <= frames
    # Each tracked line is its frame's own detection (its nearest points) moved onto the
    # track: near it, not on it.
    moved = []
    for (f, _), line in tracked.items():
        mine = [c[: len(line)] for (g, _), c in each.items() if g == f and len(c) >= len(line)]
        moved.append(min(np.abs(c[:, :2] - line[:, :2]).max() * 111_000 for c in mine))
    assert 0.0 < np.median(moved) < 2.0, moved


def test_rerunning_a_stage_replaces_its_results(service, calibrated):
    run_lanes(service.ctx, calibrated)
    first = [o.coordinates for o in repo.observations(service.sessions(), calibrated)]
    with service.sessions() as s:  # as if the worker died after writing, before finishing
        repo.set_status(s, calibrated, "detecting")
        s.commit()
    run_lanes(service.ctx, calibrated)
    again = [o.coordinates for o in repo.observations(service.sessions(), calibrated)]
    assert again == first
    assert run_fusion(service.ctx, calibrated) == "mapped"
    lanes = row_count(service, "map_lanes")
    with service.sessions() as s:  # died after fusing, before the status was written
        repo.set_status(s, calibrated, "detecting")
        s.commit()
    assert run_fusion(service.ctx, calibrated) == "mapped"
    assert row_count(service, "map_lanes") == lanes
    assert run_fusion(service.ctx, calibrated) == "mapped"  # mapped already: nothing to do
    assert row_count(service, "map_lanes") == lanes


def test_a_calibrated_segment_is_not_calibrated_again(service, calibrated):
    service.queued("lanes")
    assert run_calibration(service.ctx, calibrated) == "calibrated"
    assert service.queued("lanes") == [("lanes.detect_segment", [calibrated])]
    assert status(service, calibrated)["attempts"] == 1


def test_too_little_turning_is_its_own_final_status(service, simulated):
    seg_id = upload(service, simulated.folders[0])
    assert run_calibration(service.ctx, seg_id) == "insufficient_rotation"
    st = status(service, seg_id)
    assert st["status"] == "insufficient_rotation" and "r_z_min" in st["error"]
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    assert cam["verdict"] == "insufficient_rotation" and cam["fx"] is None
    assert service.queued("lanes") == []


def test_a_straight_segment_fits_its_focal_length_on_its_devices_pairs(
    service, calibrated, simulated
):
    seg_id = upload(service, simulated.folders[0], device_id="cam-A")
    assert run_calibration(service.ctx, seg_id) == "calibrated"
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    own = service.client.get(f"/segments/{calibrated}/intrinsics", headers=service.auth()).json()
    # None of its own pairs turned enough: the pooled fit is the corner's.
    assert cam["camera_source"] == "pooled" and cam["pooled_segments"] == 2
    # (equal but for the rounding of the pairs it keeps)
    assert (
        cam["fx"] == pytest.approx(own["fx"], rel=1e-4) and cam["frames_used"] == own["frames_used"]
    )


def test_a_fault_is_retried_then_fails_the_segment_with_its_reason(service, simulated):
    seg_id = upload(service, simulated.folders[0])
    calls = []

    def broken_stage(ctx, segment_id):
        calls.append(segment_id)
        raise OSError("the disk went away")

    @service.celery.task(bind=True, name="test.broken_stage", max_retries=None)
    def broken(self, segment_id):
        return run_stage(self, broken_stage, segment_id, service.ctx)

    broken.apply(args=[seg_id])  # eager: each retry runs at once, in this process
    assert calls == [seg_id] * (1 + service.settings.task_max_retries)
    st = status(service, seg_id)
    assert st["status"] == "failed" and "OSError: the disk went away" in st["error"]


def test_a_segment_without_calibration_fails_with_its_reason(service, simulated):
    seg_id = upload(service, simulated.folders[1])
    assert run_stage(None, run_lanes, seg_id, service.ctx) == "failed"
    assert "no calibration" in status(service, seg_id)["error"]


def test_stuck_segments_are_enqueued_again(service, simulated):
    seg_id = upload(service, simulated.folders[0])
    service.queued("calibration")
    assert reconcile(service.ctx) == []  # just uploaded: not stuck yet
    with service.sessions() as s:
        seg = repo.get(s, seg_id)
        seg.status, seg.updated_at = "calibrating", utcnow() - timedelta(hours=1)
        s.commit()
    assert reconcile(service.ctx) == [seg_id]
    assert service.queued("calibration") == [("calibration.fit_segment", [seg_id])]
    assert reconcile(service.ctx) == []  # re-enqueued once per period


def test_a_segment_whose_stages_keep_dying_is_given_up(service, simulated):
    """A worker killed mid-stage gives the message back; after ``max_attempts`` stage starts
    the segment fails instead of killing worker after worker."""
    seg_id = upload(service, simulated.folders[0])
    with service.sessions() as s:
        seg = repo.get(s, seg_id)  # its calibration started max_attempts times, never ended
        seg.status, seg.attempts = "calibrating", service.settings.max_attempts
        s.commit()
    assert run_stage(None, run_calibration, seg_id, service.ctx) == "failed"
    st = status(service, seg_id)
    assert st["status"] == "failed" and st["error"].startswith("gave up after 10 attempts")


def test_a_wide_video_is_calibrated_on_a_resized_copy_and_reported_at_its_size(service, tmp_path):
    from sim.recorder import SimulationRequest, simulate

    req = SimulationRequest(tmp_path / "wide", "rural", 7, frames=12, width=1280, height=720)
    seg_id = upload(service, simulate(req)[0])
    run_calibration(service.ctx, seg_id)
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    assert (cam["width"], cam["height"], cam["cx"], cam["cy"]) == (1280, 720, 640.0, 360.0)
    with service.sessions() as s:  # the lane stage on a focal length given for the test
        cal = repo.calibration(s, seg_id)
        cal.result = {**cal.result, "fx": 1000.0, "fy": 1000.0, "verdict": "calibrated"}
        repo.set_status(s, seg_id, "calibrated")
        s.commit()
    seen = []
    detector = service.ctx.detector()
    detect = detector.detect
    detector.detect = lambda image, K, T: seen.append((image.shape, K[0, 0])) or detect(image, K, T)
    assert run_lanes(service.ctx, seg_id) == "detecting"
    assert seen and all(shape == (540, 960, 3) and fx == 750.0 for shape, fx in seen)


def test_a_gpx_track_in_utc_is_read_from_the_uploads_start_time(service, corner):
    """The upload's ``recorded_at`` comes back from either database as an aware UTC time,
    and the worker counts the GPX's UTC times from it."""
    import json

    started = json.loads((corner / "gps_truth.json").read_text())["recorded_at"]
    gpx = (corner / "gps.gpx").read_bytes()
    r = post(service, (corner / "video.mp4").read_bytes(), gpx, recorded_at=started)
    seg_id = r.json()["id"]
    with service.sessions() as s:
        assert repo.get(s, seg_id).recorded_at.utcoffset().total_seconds() == 0
    assert run_calibration(service.ctx, seg_id) == "calibrated"
