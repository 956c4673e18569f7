"""A known camera per device: set, read and forgotten over the API by its owner (or an admin
key), a bad camera refused with the key at fault, the calibration stage giving the device's
segments that camera instead of a fit (scaled to the video, or the segment failed where the
shapes differ), and the operator's ``lanemap devices`` commands on the service's database."""

from __future__ import annotations

import json
import re
import subprocess

import numpy as np
import pytest
from sqlalchemy.orm import Session

from geometry.camera_file import camera_from_json, camera_json
from mapping_service.contributors.keys import create_key
from mapping_service.core.database import engine_for
from mapping_service.segments import device_cameras
from mapping_service.segments import repository as repo
from mapping_service.workers.calibration_stage import run_calibration
from mapping_service.workers.lane_stage import run_lanes
from mapping_service.workers.tasks import run_stage
from tests.service.live import LANEMAP
from tests.service.test_workers import upload

CAMERA = {"fx": 500.0, "fy": 500.0, "cx": 240.0, "cy": 160.0, "width": 480, "height": 320,
          "camera_height_m": 1.4, "pitch_deg": 2.0, "roll_deg": -0.5, "yaw_deg": 1.0}  # fmt: skip
MOUNT = ("camera_height_m", "pitch_deg", "roll_deg", "yaw_deg")


def put(service, device_id, body, key=None, **params):
    headers = {**service.auth(key), "Content-Type": "application/json"}
    return service.client.put(  # json.dumps: NaN and Infinity as Python's json writes them
        f"/devices/{device_id}/camera", content=json.dumps(body), params=params, headers=headers
    )


def get(service, device_id, key=None, **params):
    return service.client.get(
        f"/devices/{device_id}/camera", params=params, headers=service.auth(key)
    )


def delete(service, device_id, key=None, **params):
    return service.client.delete(
        f"/devices/{device_id}/camera", params=params, headers=service.auth(key)
    )


def _close(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (a[k] is None and b[k] is None) or a[k] == pytest.approx(b[k], abs=1e-9) for k in a
    )


def test_a_device_camera_is_set_read_replaced_and_forgotten(service, simulated):
    r = put(service, "cam-7", CAMERA)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["device_id"] == "cam-7" and body["camera"] == {
        **CAMERA,
        "distortion": None,
    }  # a pinhole
    assert get(service, "cam-7").json() == body
    # The simulator's calibration.json (OpenLane form) replaces it, stored in the other form.
    sim_file = json.loads((simulated.folders[0] / "calibration.json").read_text())
    r = put(service, "cam-7", sim_file)
    assert r.status_code == 200, r.text
    stored = r.json()["camera"]
    assert _close(stored, {"distortion": None, **camera_json(sim_file)})  # a pinhole
    assert stored["width"] == 480 and stored["height"] == 320
    for k in MOUNT:  # the mount the simulator drew, back from its extrinsic
        assert stored[k] == pytest.approx(sim_file[k], abs=1e-6)
    assert r.json()["created_at"] == body["created_at"]
    assert get(service, "cam-7").json()["camera"] == stored
    assert delete(service, "cam-7").status_code == 204
    r = get(service, "cam-7")
    assert r.status_code == 404 and r.json()["field"] == "device_id"
    assert delete(service, "cam-7").status_code == 404


def test_a_device_camera_is_its_owners_and_an_admin_may_set_anyones(service):
    assert put(service, "cam-7", CAMERA).status_code == 200
    mine = get(service, "cam-7").json()
    # Another contributor's key sees nothing of it, and their own cam-7 is another device.
    assert get(service, "cam-7", service.other_key).status_code == 404
    assert delete(service, "cam-7", service.other_key).status_code == 404
    assert put(service, "cam-7", {**CAMERA, "fx": 700.0}, service.other_key).status_code == 200
    assert get(service, "cam-7").json() == mine
    r = get(service, "cam-7", service.other_key, contributor_id=mine["contributor_id"])
    assert r.status_code == 403 and r.json()["field"] == "contributor_id"

    with service.sessions() as s:
        admin = create_key(s, "operator", ["admin"]).key
        s.commit()
    r = put(service, "cam-9", CAMERA, admin, contributor_id=mine["contributor_id"])
    assert r.status_code == 200 and r.json()["contributor_id"] == mine["contributor_id"]
    assert get(service, "cam-9").json()["camera"] == {
        **CAMERA,
        "distortion": None,
    }  # the owner's own key sees it
    assert get(service, "cam-9", admin).status_code == 404  # the admin's own devices: none
    r = put(service, "cam-9", CAMERA, admin, contributor_id=999999)
    assert r.status_code == 404 and r.json()["field"] == "contributor_id"


K = [[500.0, 0.0, 240.0], [0.0, 500.0, 160.0], [0.0, 0.0, 1.0]]
OPENLANE = {
    "intrinsic": K,
    "extrinsic": [[1, 0, 0, 1.5], [0, 1, 0, 0], [0, 0, 1, 1.4], [0, 0, 0, 1]],
}


@pytest.mark.parametrize(
    "body, field",
    [
        ({**CAMERA, "fx": 0.0}, "fx"),
        ({**CAMERA, "fy": -500.0}, "fy"),
        ({**CAMERA, "fx": "500"}, "fx"),
        ({**CAMERA, "cy": float("nan")}, "cy"),
        ({**CAMERA, "cx": 481.0}, "cx"),
        ({**CAMERA, "camera_height_m": 0.0}, "camera_height_m"),
        ({**CAMERA, "camera_height_m": 14.0}, "camera_height_m"),
        ({k: v for k, v in CAMERA.items() if k != "camera_height_m"}, "camera_height_m"),
        ({**CAMERA, "pitch_deg": float("inf")}, "pitch_deg"),
        ({**CAMERA, "height": None}, "height"),
        ({**CAMERA, "width": 480.5}, "width"),
        ({"cx": 240.0}, "fx"),
        ({**OPENLANE, "intrinsic": [[500.0, 0.0], [0.0, 500.0]]}, "intrinsic"),
        ({**OPENLANE, "intrinsic": [K[0], [0, -1.0, 160], K[2]]}, "intrinsic[1][1]"),
        ({**OPENLANE, "intrinsic": [[500.0, 3.0, 240], K[1], K[2]]}, "intrinsic[0][1]"),
        ({**OPENLANE, "extrinsic": [[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1.4], [0, 0, 0, 1]]},
         "extrinsic"),
        ({**OPENLANE, "extrinsic": [[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1]]},
         "extrinsic[2][3]"),
    ],
)  # fmt: skip
def test_a_bad_camera_is_a_422_that_names_the_key(service, body, field):
    r = put(service, "cam-7", body)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field and field in r.json()["message"]
    assert get(service, "cam-7").status_code == 404  # nothing kept


def test_a_bad_device_id_or_body_is_a_422(service):
    r = put(service, "cam%01-7", CAMERA)  # a control character, sent percent-encoded
    assert r.status_code == 422 and r.json()["field"] == "device_id"
    assert put(service, "x" * 201, CAMERA).status_code == 422
    assert put(service, "cam-7", [1, 2]).status_code == 422
    r = service.client.put("/devices/cam-7/camera", content=b"{", headers=service.auth())
    assert r.status_code == 422


def test_the_calibration_stage_gives_a_devices_segments_its_known_camera(service, simulated):
    """The first simulated drive never turns enough to fit a focal length (it would end
    ``insufficient_rotation``); with its device's camera known it is calibrated with that
    camera, and the lane stage runs on it."""
    known = json.loads((simulated.folders[0] / "calibration.json").read_text())
    assert put(service, "dashcam-1", known).status_code == 200
    seg_id = upload(service, simulated.folders[0], device_id="dashcam-1")
    service.queued("calibration")
    assert run_calibration(service.ctx, seg_id) == "calibrated"
    assert service.queued("lanes") == [("lanes.detect_segment", [seg_id])]
    with service.sessions() as s:
        stored = dict(repo.calibration(s, seg_id).result)
    want = camera_json(known)
    assert {k: stored[k] for k in want} == pytest.approx(want, abs=1e-9)
    assert stored["camera_source"] == "known" and stored["verdict"] == "calibrated"
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    assert cam["camera_source"] == "known" and cam["verdict"] == "calibrated"
    assert cam["fx"] == pytest.approx(known["intrinsic"][0][0])
    assert np.ravel(cam["K"]).tolist() == pytest.approx(np.ravel(known["intrinsic"]).tolist())
    assert cam["camera_height_m"] == pytest.approx(known["camera_height_m"], abs=1e-6)
    assert run_lanes(service.ctx, seg_id) == "detecting"
    assert service.ctx.detector().calls > 0


def test_a_known_camera_is_scaled_to_the_video_or_fails_a_segment_of_another_shape(
    service, simulated
):
    doubled = {**CAMERA, "fx": 1000.0, "fy": 1000.0, "cx": 480.0, "cy": 320.0, "width": 960,
               "height": 640}  # fmt: skip
    assert put(service, "big", doubled).status_code == 200
    seg_id = upload(service, simulated.folders[1], device_id="big")
    assert run_calibration(service.ctx, seg_id) == "calibrated"
    cam = service.client.get(f"/segments/{seg_id}/intrinsics", headers=service.auth()).json()
    assert (cam["fx"], cam["cx"], cam["cy"], cam["width"], cam["height"]) == (
        500.0, 240.0, 160.0, 480, 320,
    )  # fmt: skip

    square = {**CAMERA, "cx": 320.0, "cy": 320.0, "width": 640, "height": 640}
    assert put(service, "square", square, service.other_key).status_code == 200
    other = upload_as(service, simulated.folders[1], service.other_key, device_id="square")
    assert run_stage(None, run_calibration, other, service.ctx) == "failed"
    st = status_as(service, other, service.other_key)
    assert "640x640" in st["error"] and "480x320" in st["error"]


def upload_as(service, folder, key, **fields) -> str:
    from tests.service.test_api_upload import post

    video, gps = (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes()
    r = post(service, video, gps, key=key, **fields)
    assert r.status_code == 202, r.text
    return r.json()["id"]


def status_as(service, seg_id, key) -> dict:
    return service.client.get(f"/segments/{seg_id}", headers=service.auth(key)).json()


def _lanemap(env, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [LANEMAP, *args], env=env.env, capture_output=True, text=True, timeout=120
    )


def test_an_operator_sets_and_shows_a_devices_camera(live, tmp_path):
    env = live()
    made = env.run("keys", "create", "fleet")
    contributor = re.search(r"contributor (\d+)", made).group(1)
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({**CAMERA, "verdict": "calibrated", "K": None}))
    done = _lanemap(env, "devices", "set-camera", "cam-3", "--camera", str(path),
                    "--contributor-id", contributor)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout) == CAMERA
    shown = env.run("devices", "show", "cam-3", "--contributor-id", contributor)
    assert json.loads(shown) == CAMERA
    engine = engine_for(env.database_url)
    with Session(engine) as s:
        row = device_cameras.get_camera(s, int(contributor), "cam-3")
        assert row is not None and row.camera == CAMERA
    engine.dispose()

    path.write_text(json.dumps({**CAMERA, "camera_height_m": 25.0}))
    bad = _lanemap(env, "devices", "set-camera", "cam-3", "--camera", str(path),
                   "--contributor-id", contributor)  # fmt: skip
    assert (
        bad.returncode == 2 and "camera_height_m" in bad.stderr and "The camera file" in bad.stderr
    )
    nobody = _lanemap(env, "devices", "show", "cam-3", "--contributor-id", "999")
    assert nobody.returncode == 1 and "no known camera" in nobody.stderr


def test_deleting_a_contributors_data_forgets_their_device_cameras(service, simulated):
    camera = json.loads((simulated.folders[0] / "calibration.json").read_text())
    r = service.client.put("/devices/cam-9/camera", json=camera, headers=service.auth())
    assert r.status_code == 200, r.text
    assert service.client.delete("/contributors/me/data", headers=service.auth()).status_code == 202
    r = service.client.get("/devices/cam-9/camera", headers=service.auth())
    assert r.status_code == 404


def test_a_camera_taken_back_is_not_borrowed_by_the_devices_next_segments(service, simulated):
    """After DELETE, a drive of the device that never turns is fitted (and abstains), not given
    the taken-back camera through a segment that had it."""
    known = json.loads((simulated.folders[0] / "calibration.json").read_text())
    assert put(service, "dashcam-2", known).status_code == 200
    first = upload(service, simulated.folders[0], device_id="dashcam-2")
    assert run_calibration(service.ctx, first) == "calibrated"
    r = service.client.delete("/devices/dashcam-2/camera", headers=service.auth())
    assert r.status_code == 204
    second = upload(service, simulated.folders[1], device_id="dashcam-2")
    assert run_calibration(service.ctx, second) != "calibrated" or (
        service.client.get(f"/segments/{second}/intrinsics", headers=service.auth()).json()[
            "camera_source"
        ]
        == "segment"
    )


def test_a_device_id_that_cannot_be_stored_is_a_422_on_every_method(service):
    for method in ("GET", "DELETE"):
        r = service.client.request(method, "/devices/cam%00x/camera", headers=service.auth())
        assert r.status_code == 422 and r.json()["field"] == "device_id", (method, r.text)


def test_a_known_lens_distortion_reaches_the_segments_camera(service):
    """The lane worker undistorts with the segment's camera: a device's known lens must not
    be dropped on the way (stored camera, then the segment's calibration at its video size)."""
    lens = {**CAMERA, "distortion": [-0.21, 0.012]}
    r = put(service, "wide-cam", lens)
    assert r.status_code == 200, r.text
    stored = r.json()["camera"]
    assert stored["distortion"] == pytest.approx(lens["distortion"])
    calibration = device_cameras.calibration_of(stored, 960, 640, 0.03)  # twice the size
    camera = camera_from_json(calibration)
    assert camera.distortion == pytest.approx((-0.21, 0.012))
    assert camera.K[0, 0] == pytest.approx(1000.0)
