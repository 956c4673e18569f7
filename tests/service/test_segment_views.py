"""What the web page reads of a contributor's segments, on a real segment through the real
stages (the shipped camera networks, the fake lane detector): the list, the calibration
picture's data (in the video's pixels, with the band the fit used), the drawn frames and the
track, each shown to the segment's contributor only and deleted with their data."""

from __future__ import annotations

import cv2
import numpy as np

from calibration.focal_fit import band_coefficient
from mapping_service.segments import repository as repo
from mapping_service.workers.frame_previews import lane_colour
from mapping_service.workers.lane_stage import run_lanes
from tests.service.conftest import blob_files
from tests.service.test_workers import calibrated, upload  # noqa: F401 (a fixture)


def get(service, path, key=None):
    return service.client.get(path, headers=service.auth(key))


def test_the_list_holds_the_keys_own_segments_newest_first(service, simulated):
    first = upload(service, simulated.folders[0])
    second = upload(service, simulated.folders[1])
    body = get(service, "/segments").json()
    assert [s["id"] for s in body["segments"]] == [second, first] and body["total"] == 2
    assert body["segments"][0]["status"] == "uploaded"
    assert body["segments"][0]["progress"] == {"done": 0, "total": 0}
    page = get(service, "/segments?limit=1&offset=1").json()
    assert [s["id"] for s in page["segments"]] == [first] and page["total"] == 2
    assert get(service, "/segments", service.other_key).json() == {"segments": [], "total": 0}
    assert service.client.get("/segments").status_code == 401
    assert get(service, "/segments?limit=0").status_code == 422


def test_the_calibration_picture_is_the_fit_in_the_videos_pixels(service, calibrated):  # noqa: F811
    seg_id = calibrated
    cam = get(service, f"/segments/{seg_id}/intrinsics").json()
    pic = get(service, f"/segments/{seg_id}/calibration").json()
    assert pic["fx"] == cam["fx"] and pic["width"] == cam["width"]
    assert pic["frames_used"] == cam["frames_used"] == sum(p["used"] for p in pic["pairs"])
    # Every pair is drawn whose turn is known (the longest pairs at the track's end are not).
    assert (
        pic["frames_total"] == cam["frames_total"] >= len(pic["pairs"]) > 0.8 * cam["frames_total"]
    )
    assert pic["r_z_threshold"] >= pic["r_z_min"] > 0  # per 0.1 s; this video is 10 fps
    assert all(abs(p["rz"]) >= pic["r_z_threshold"] for p in pic["pairs"] if p["used"])
    assert pic["fit_width"] <= pic["width"]
    # The band is the one the fit used: at the fit's size, c(r, W_fit) f_fit^2, scaled back.
    with service.sessions() as s:
        stored = repo.calibration(s, seg_id).result["pairs"]
    scale = cam["width"] / pic["fit_width"]
    assert stored["fit_width"] == pic["fit_width"]
    for b in pic["band"][:: len(pic["band"]) // 5]:
        half = band_coefficient(b["rz"], stored["fit_width"]) * (cam["fx"] / scale) ** 2 * scale
        assert np.isclose(b["upper"] - cam["fx"], half, atol=0.02)
        assert np.isclose(cam["fx"] - b["lower"], half, atol=0.02)
    # Each used pair's estimate, scaled to the video, is what the stored fit saw.
    drawn = [i for i, r in enumerate(stored["rz"]) if r is not None]
    k = next(j for j, i in enumerate(drawn) if stored["used"][i])
    assert np.isclose(pic["pairs"][k]["f_hat"], stored["f_hat"][drawn[k]] * scale, atol=0.01)
    assert get(service, f"/segments/{seg_id}/calibration", service.other_key).status_code == 404


def test_before_calibration_the_picture_says_not_yet(service, simulated):
    seg_id = upload(service, simulated.folders[0])
    r = get(service, f"/segments/{seg_id}/calibration")
    assert r.status_code == 409 and "not calibrated yet" in r.json()["message"]


def test_the_lane_stage_draws_frames_and_keeps_the_track(service, calibrated):  # noqa: F811
    seg_id = calibrated
    assert get(service, f"/segments/{seg_id}/track").json()["features"] == []
    assert run_lanes(service.ctx, seg_id) == "detecting"
    frames = get(service, f"/segments/{seg_id}/frames").json()
    assert 1 <= len(frames) <= 4
    assert all(f["lanes"] == 2 for f in frames)  # the fake detector's two lines
    r = get(service, frames[0]["url"])
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    seg = get(service, f"/segments/{seg_id}").json()
    assert img.shape[1] <= seg["width"] and img.shape[0] <= seg["height"]
    # The fake's lanes (category 1, white paint) are drawn in their colour on the road.
    near = np.abs(img.astype(int) - lane_colour(1)[::-1]).sum(2) < 60
    assert near[img.shape[0] // 2 :].sum() > 50
    assert get(service, frames[0]["url"], service.other_key).status_code == 404
    assert get(service, f"/segments/{seg_id}/frames/99999.jpg").status_code == 404
    track = get(service, f"/segments/{seg_id}/track").json()["features"]
    coords = track[0]["geometry"]["coordinates"]
    assert len(coords) >= 3 and all(len(c) == 3 for c in coords)
    assert get(service, f"/segments/{seg_id}/track", service.other_key).status_code == 404


def test_rerunning_the_lane_stage_replaces_its_frames(service, calibrated):  # noqa: F811
    seg_id = calibrated
    run_lanes(service.ctx, seg_id)
    before = get(service, f"/segments/{seg_id}/frames").json()
    n_blobs = len(blob_files(service.settings))
    with service.sessions() as s:
        repo.set_status(s, seg_id, "calibrated", 0, 0)
        s.commit()
    run_lanes(service.ctx, seg_id)
    assert get(service, f"/segments/{seg_id}/frames").json() == before
    assert len(blob_files(service.settings)) == n_blobs


def test_drawn_frames_are_deleted_with_the_contributors_data(service, calibrated):  # noqa: F811
    seg_id = calibrated
    run_lanes(service.ctx, seg_id)
    url = get(service, f"/segments/{seg_id}/frames").json()[0]["url"]
    assert service.client.delete("/contributors/me/data", headers=service.auth()).status_code == 202
    assert blob_files(service.settings) == []
    assert get(service, f"/segments/{seg_id}/frames").json() == []
    assert get(service, url).status_code == 404
