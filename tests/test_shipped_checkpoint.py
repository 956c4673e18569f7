"""The checkpoint shipped in the repository loads through ``model.inference`` (no path given)
and calibrates a short simulator drive it never saw, round a town corner, within the issue's
tolerances: focal length within 8 % (the 90th-percentile target), camera height and pitch
within twice the median targets (0.16 m, 1 degree); calling it calibrated only with the truth
inside the stated intervals."""

import json

from geometry.gps_files import read_track
from mapping_service.workers.camera_calibration import calibrate_frames
from model.inference import DEFAULT_DEPTH_CHECKPOINT, NetworkCameraEstimator, read_frames


def test_the_shipped_checkpoint_is_small_and_loads_by_default():
    assert DEFAULT_DEPTH_CHECKPOINT.stat().st_size <= 20 * 2**20
    estimator = NetworkCameraEstimator()
    assert estimator.size == (256, 160)


def test_the_shipped_checkpoint_calibrates_an_unseen_corner(corner):
    truth = json.loads((corner / "calibration.json").read_text())
    frames, fps = read_frames(corner / "video.mp4")
    track = read_track(corner / "gps.csv")
    cal, diag = calibrate_frames(frames, fps, NetworkCameraEstimator(), 0.03, track)
    f_true = truth["intrinsic"][0][0]
    # 6 s, one corner: few straight pairs show the road, so the mount's intervals are wide
    # and the verdict may be low_confidence; it is calibrated only with the truth inside them.
    assert cal.verdict.value in ("calibrated", "low_confidence"), cal.verdict
    if cal.verdict.value == "calibrated":
        for value, (lo, hi) in (
            (f_true, cal.focal_interval),
            (truth["camera_height_m"], cal.height_interval_m),
            (truth["pitch_deg"], cal.pitch_interval_deg),
            (truth["roll_deg"], cal.roll_interval_deg),
        ):
            assert lo <= value <= hi
    assert abs(cal.fx - f_true) / f_true < 0.08
    assert abs(cal.camera_height_m.value - truth["camera_height_m"]) < 0.16
    assert abs(cal.pitch_deg.value - truth["pitch_deg"]) < 1.0
    assert diag.used.sum() >= 10
    assert diag.road_from_flow
