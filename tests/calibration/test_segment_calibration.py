import json

import numpy as np
import pytest

from calibration.focal_fit import FocalObservations
from calibration.mounting import fit_ground_plane
from calibration.segment_calibration import Verdict, calibrate_segment
from geometry.camera import mount_rotation, mount_transform
from geometry.transforms import se3_inverse, transform_points
from tests.conftest import CALIBRATION_JSON_KEYS

W, H = 480, 320


def _planes(rng, n, height, pitch, roll):
    T = mount_transform(height, pitch, roll, 0.0)
    out = []
    for _ in range(n):
        road = np.column_stack(
            [rng.uniform(-5, 5, 400), rng.uniform(3, 30, 400), rng.normal(0, 0.03, 400)]
        )
        out.append(fit_ground_plane(transform_points(se3_inverse(T), road), seed=len(out)))
    return out


def test_a_turning_segment_is_calibrated_with_its_mounting():
    rng = np.random.default_rng(1)
    f, n = 380.0, 200
    rz = np.r_[rng.uniform(0.03, 0.12, 60), rng.uniform(-0.01, 0.01, n - 60)]
    band = 2 * f**2 / (W**2 * np.abs(rz))
    f_hat = f + band * rng.uniform(-0.9, 0.2, n)
    pitch, roll, yaw = np.radians(2.5), np.radians(-0.8), np.radians(1.2)
    travel = (mount_rotation(pitch, roll, yaw).T @ [0.0, 1.0, 0.0]) * rng.uniform(1, 2, (40, 1))
    cal = calibrate_segment(
        FocalObservations(f_hat, rz, W),
        H,
        np.column_stack([rng.normal(241, 3, n), rng.normal(158, 3, n)]),
        _planes(rng, 20, 1.45, pitch, roll),
        travel,
    )
    assert cal.verdict is Verdict.CALIBRATED
    assert abs(cal.fx - f) / f < 0.03 and cal.fx == cal.fy
    assert cal.frames_used == 60 and cal.frames_total == n
    assert abs(cal.cx - 241) < 1.5 and abs(cal.cy - 158) < 1.5
    assert cal.camera_height_m.value == pytest.approx(1.45, abs=0.02)
    assert cal.pitch_deg.value == pytest.approx(2.5, abs=0.1)
    assert cal.roll_deg.value == pytest.approx(-0.8, abs=0.1)
    assert cal.yaw_deg.value == pytest.approx(1.2, abs=0.05)
    out = json.loads(json.dumps(cal.to_json()))
    for key in (*CALIBRATION_JSON_KEYS, "K"):
        assert key in out
    assert out["verdict"] == "calibrated"


def test_a_straight_segment_gets_no_made_up_focal_length():
    rng = np.random.default_rng(2)
    rz = rng.uniform(-0.02, 0.02, 100)
    cal = calibrate_segment(
        FocalObservations(rng.uniform(300, 500, 100), rz, W),
        H,
        np.tile([240.0, 160.0], (100, 1)),
        [],
        np.zeros((0, 3)),
    )
    assert cal.verdict is Verdict.INSUFFICIENT_ROTATION
    assert cal.fx is None and cal.K is None
    assert cal.max_abs_rz == pytest.approx(np.abs(rz).max())
    assert cal.to_json()["fx"] is None


def test_a_few_turning_frames_give_low_confidence():
    rz = np.r_[np.full(4, 0.05), np.zeros(50)]
    cal = calibrate_segment(
        FocalObservations(np.full(54, 400.0), rz, W),
        H,
        np.tile([240.0, 160.0], (54, 1)),
        [],
        np.zeros((0, 3)),
    )
    assert cal.verdict is Verdict.LOW_CONFIDENCE and cal.fx is not None


def test_a_fit_on_a_resized_copy_scales_back_to_the_video():
    from calibration.mounting import RobustValue
    from calibration.segment_calibration import SegmentCalibration, Verdict

    angle = RobustValue(2.0, 0.1, 10)
    small = SegmentCalibration(
        Verdict.CALIBRATED, 960, 540, 800.0, 800.0, 480.0, 270.0, 0.03, 20, 40, 0.08, 4.0,
        (780.0, 820.0), RobustValue(1.4, 0.05, 10), angle, angle, angle,
    )  # fmt: skip
    big = small.at_size(1920, 1080)
    assert (big.width, big.height, big.fx, big.fy, big.cx, big.cy) == (
        1920,
        1080,
        1600,
        1600,
        960,
        540,
    )
    assert big.focal_interval == (1560.0, 1640.0) and big.residual == 8.0
    assert big.camera_height_m == small.camera_height_m and big.pitch_deg == small.pitch_deg
    assert small.at_size(960, 540) == small
