"""Real footage through the calibration: KITTI odometry 06 (``../shared/data``), a real,
rectified, grayscale, 5 s straight drive with its true camera and surveyed trajectory, as an
upload (``tests.real_footage``). It turns about one degree in all, so the focal length is not
observable from turns: the answer must be an honest abstention, or the true camera within
the stated intervals; never a confident wrong one."""

import pytest

from geometry.gps_files import read_track
from mapping_service.segments.upload_checks import check_track, probe_video
from mapping_service.workers.camera_calibration import calibrate_frames
from model.inference import NetworkCameraEstimator, read_frames
from tests.real_footage import kitti_upload


@pytest.fixture(scope="module")
def kitti(shared_data, tmp_path_factory):
    return kitti_upload(shared_data / "kitti-odometry-06", tmp_path_factory.mktemp("kitti"))


def test_the_real_clip_is_an_upload_the_service_accepts(kitti):
    video, gps, camera = kitti
    info = probe_video(video)
    assert (info.width, info.height) == (camera["width"], camera["height"]) == (1226, 370)
    assert 5.0 < info.duration_s < 5.6
    assert check_track(gps, info).t[-1] > 5.0


def test_a_real_straight_drive_abstains_or_states_the_truth(kitti):
    video, gps, camera = kitti
    frames, fps = read_frames(video)
    assert frames.shape[0] == 51 and (frames[..., 0] == frames[..., 2]).all()  # grayscale
    cal, _ = calibrate_frames(frames, fps, NetworkCameraEstimator(), 0.03, read_track(gps))
    if cal.fx is None:
        assert cal.verdict.value == "insufficient_rotation"
        # Without a focal length the road's flow gives only focal x height: no height interval.
        assert cal.to_json()["height_interval_m"] is None
    else:
        lo, hi = cal.focal_interval
        inside = lo <= camera["fx"] <= hi
        assert cal.verdict.value != "calibrated" or inside, (cal.fx, cal.focal_interval)
    assert cal.max_abs_rz < 0.03  # it never turned that much: no pair was used
    assert cal.frames_used == 0 or cal.verdict.value != "calibrated"
