import dataclasses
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


def _corner_drive(rng, f, start_s):
    """Turning pairs (0.2-0.4 rad, long baselines) starting at ``start_s``, each off by
    at most a third of its band."""
    rz = rng.uniform(0.2, 0.4, len(start_s)) * rng.choice([-1, 1], len(start_s))
    band = 2 * f**2 / (W**2 * np.abs(rz))
    return FocalObservations(f + band * rng.uniform(-0.3, 0.3, len(rz)), rz, W, 1.0, start_s)


def _mounted(obs, planes, times=None):
    return calibrate_segment(obs, H, np.array([[240.0, 160.0]]), planes, np.zeros((0, 3)), 0.03,
                             plane_times_s=times)  # fmt: skip


def test_one_stretch_of_road_is_not_enough_to_be_calibrated():
    """Sixty pairs, all from one corner 2 s long: one look at the camera, however many pairs;
    the same pairs spread over a 40 s drive are calibrated."""
    rng = np.random.default_rng(5)
    planes = _planes(rng, 12, 1.45, 0.03, 0.0)
    times = np.linspace(0, 40, 12)
    one = _mounted(_corner_drive(rng, 400.0, rng.uniform(10.0, 12.0, 60)), planes, times)
    many = _mounted(_corner_drive(rng, 400.0, rng.uniform(0.0, 40.0, 60)), planes, times)
    assert one.verdict is Verdict.LOW_CONFIDENCE and one.focal_blocks == 1
    assert any("stretch" in r for r in one.reasons)
    assert many.verdict is Verdict.CALIBRATED and many.focal_blocks >= 10, many.reasons
    lo, hi = many.focal_interval
    assert lo <= many.fx <= hi and (hi - lo) / many.fx < 0.06


@pytest.mark.parametrize(("height", "roll_deg"), [(4.2, 0.0), (0.6, 0.0), (1.4, 18.0)])
def test_a_mount_no_car_has_is_never_calibrated(height, roll_deg):
    rng = np.random.default_rng(6)
    planes = _planes(rng, 12, height, 0.03, np.radians(roll_deg))
    drive = _corner_drive(rng, 400.0, rng.uniform(0.0, 40.0, 60))
    cal = _mounted(drive, planes, np.arange(12.0) * 4)
    assert cal.fx == pytest.approx(400.0, rel=0.02)
    assert cal.verdict is Verdict.LOW_CONFIDENCE
    assert any("outside" in r or "beyond" in r for r in cal.reasons), cal.reasons


def test_mount_intervals_from_one_stretch_are_as_wide_as_its_spread():
    """Twelve road planes seen within 3 s: the bootstrap cannot tell their spread from the
    camera's, so the interval is that of one value (+-1.645 spreads), and not calibrated."""
    rng = np.random.default_rng(7)
    planes = _planes(rng, 12, 1.45, 0.03, 0.0)
    noisy = [dataclasses.replace(p, height=p.height + rng.normal(0, 0.2)) for p in planes]
    drive = _corner_drive(rng, 400.0, rng.uniform(0.0, 40.0, 60))
    cal = _mounted(drive, noisy, np.linspace(0, 2.5, 12))
    lo, hi = cal.height_interval_m
    assert hi - lo >= 2 * 1.645 * cal.camera_height_m.spread * 0.99
    assert cal.verdict is Verdict.LOW_CONFIDENCE and any("height" in r for r in cal.reasons)


def test_what_was_not_seen_is_null_in_strict_json():
    """No road plane and no straight driving: no height, pitch, roll or yaw; the JSON says
    null (PostgreSQL's json type refuses NaN)."""
    rng = np.random.default_rng(8)
    cal = _mounted(_corner_drive(rng, 400.0, rng.uniform(0.0, 40.0, 60)), [])
    out = json.loads(json.dumps(cal.to_json(), allow_nan=False))
    assert out["fx"] is not None and out["verdict"] == "low_confidence"
    assert out["yaw_deg"] is None and out["camera_height_m"] is None
    assert out["height_interval_m"] is None
