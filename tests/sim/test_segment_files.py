"""What `lanemap simulate` writes: the upload files and ground truth in the promised layout."""

import csv
import json

import cv2
import numpy as np

from geometry.camera import PinholeCamera
from geometry.openlane import cam_from_openlane_cam, lane_to_ego
from model.inference import read_frames
from sim.recorder import SimulationRequest, simulate

OPENLANE_CATEGORIES = set(range(0, 13)) | {20, 21}


def test_layout(simulated):
    out = simulated.request.out
    assert (out / "map.geojson").is_file()
    for folder in simulated.folders:
        assert folder.parent == out / "segments"
        for name in ("video.mp4", "gps.gpx", "gps.csv", "calibration.json", "poses.json"):
            assert (folder / name).is_file(), name
        lanes = sorted((folder / "lanes").glob("*.json"))
        assert [p.name for p in lanes] == [f"{k:06d}.json" for k in range(24)]
        assert len(list((folder / "depth").glob("*.npz"))) == 24


def test_video_decodes_as_h264_with_pyav_and_opencv(simulated):
    path = simulated.folders[0] / "video.mp4"
    frames, fps = read_frames(path)
    assert frames.shape == (24, 320, 480, 3)
    assert fps == 10.0
    import av

    with av.open(str(path)) as c:
        assert c.streams.video[0].codec_context.name == "h264"
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read()
    assert ok and frame.shape == (320, 480, 3)
    # Not a blank picture: texture everywhere, sky above the road.
    assert frames[0].std() > 20
    assert frames[0][:40].mean() > frames[0][-40:].mean()


def test_calibration_json(simulated):
    cal = json.loads((simulated.folders[0] / "calibration.json").read_text())
    for key in (
        "intrinsic",
        "width",
        "height",
        "fps",
        "device_id",
        "camera_height_m",
        "pitch_deg",
        "roll_deg",
        "yaw_deg",
        "extrinsic",
    ):
        assert key in cal
    K = np.array(cal["intrinsic"])
    assert 0.5 * 480 <= K[0, 0] <= 1.3 * 480 and K[0, 0] == K[1, 1]
    assert 1.2 <= cal["camera_height_m"] <= 2.0 and abs(cal["pitch_deg"]) <= 4.0
    assert np.array(cal["extrinsic"]).shape == (4, 4)
    devices = {
        json.loads((f / "calibration.json").read_text())["device_id"] for f in simulated.folders
    }
    assert len(devices) == 2  # two vehicles, two different dashcams


def test_openlane_truth_has_the_real_files_fields_and_conventions(simulated, shared_data):
    real_path = next((shared_data / "openlane-example" / "annotations").glob("*/*.json"))
    real = json.loads(real_path.read_text())
    sim = json.loads((simulated.folders[0] / "lanes" / "000010.json").read_text())
    assert set(sim) == set(real)
    assert set(sim["lane_lines"][0]) == set(real["lane_lines"][0])
    cal = json.loads((simulated.folders[0] / "calibration.json").read_text())
    cam = PinholeCamera.from_K(np.array(sim["intrinsic"]), cal["width"], cal["height"])
    assert len(sim["lane_lines"]) >= 4
    for lane in sim["lane_lines"]:
        xyz, vis = np.array(lane["xyz"]), np.array(lane["visibility"])
        assert xyz.shape[0] == 3 and len(vis) == xyz.shape[1]
        assert np.array(lane["uv"]).shape == (2, int(vis.sum()))
        assert lane["category"] in OPENLANE_CATEGORIES
        # Same conventions as the real data: the visible xyz project onto uv with the intrinsic,
        # and the evaluator's conversion puts the lane ahead of the car, on the ground.
        uv, _ = cam.project(cam_from_openlane_cam(xyz[:, vis > 0]))
        assert np.abs(uv - np.array(lane["uv"]).T).max() < 0.5
        ego = lane_to_ego(xyz, sim["extrinsic"])
        assert np.median(ego[:, 1]) > 3.0
        near = ego[:, 1] < 10
        assert np.abs(ego[near, 2]).max() < 0.5
    # Real OpenLane files give xyz in the Waymo camera convention: x forward, so xyz[0] > 0.
    assert np.array(real["lane_lines"][0]["xyz"])[0].min() > 0
    assert np.array(sim["lane_lines"][0]["xyz"])[0].min() > 0


def test_gps_files_agree_and_are_well_formed(simulated):
    folder = simulated.folders[1]
    rows = list(csv.DictReader((folder / "gps.csv").open()))
    assert list(rows[0]) == ["t", "lat", "lon", "alt", "speed", "heading"]
    t = np.array([float(r["t"]) for r in rows])
    assert (np.diff(t) > 0).all() and t[0] >= 0 and t[-1] <= 2.4
    gpx = (folder / "gps.gpx").read_text()
    assert gpx.count("<trkpt") == len(rows)
    assert f'lat="{rows[0]["lat"]}"' in gpx


def test_worlds_recorded_one_after_another_in_one_process_keep_their_own_cameras(tmp_path):
    """A corpus renders world after world in one process when it has one worker: each
    segment's lane files must carry the camera that recorded it (they once carried the
    first world's, cached by the segment's index)."""
    for seed in (5, 6):
        req = SimulationRequest(
            out=tmp_path / str(seed), seed=seed, segments=2, vehicles=2, frames=2,
            width=160, height=96, workers=1,
        )  # fmt: skip
        for folder in simulate(req):
            cal = json.loads((folder / "calibration.json").read_text())
            for lanes in sorted((folder / "lanes").glob("*.json")):
                truth = json.loads(lanes.read_text())
                assert np.allclose(truth["intrinsic"], cal["intrinsic"]), (seed, lanes)
                assert np.allclose(truth["extrinsic"], cal["extrinsic"]), (seed, lanes)
