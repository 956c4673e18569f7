import numpy as np
import pytest

from geometry.geodesy import LocalENU, ecef_from_geodetic, geodetic_from_ecef


def test_enu_golden_and_round_trip():
    enu = LocalENU(52.0, 5.0, 10.0)
    p = enu.enu_from_geodetic([52.001, 52.0], [5.0, 5.001], [10.0, 20.0])
    # One thousandth of a degree of latitude is about 111.3 m at 52 N; of longitude 68.6 m.
    assert p[0, 1] == pytest.approx(111.3, abs=0.3)
    assert p[1, 0] == pytest.approx(68.6, abs=0.3)
    assert p[1, 2] == pytest.approx(10.0, abs=0.01)
    back = enu.geodetic_from_enu(p)
    np.testing.assert_allclose(back[:, :2], [[52.001, 5.0], [52.0, 5.001]], atol=1e-10)


def test_ecef_round_trip_and_rotation():
    e = ecef_from_geodetic(37.4, -122.1, 30.0)
    np.testing.assert_allclose(geodetic_from_ecef(e), [[37.4, -122.1, 30.0]], atol=1e-8)
    enu = LocalENU(37.4, -122.1, 30.0)
    up = ecef_from_geodetic(37.4, -122.1, 130.0) - e
    np.testing.assert_allclose(enu.rotation_enu_from_ecef() @ up[0], [0, 0, 100.0], atol=1e-6)


def test_comma2k19_poses_and_ublox_fixes_agree(shared_data):
    root = shared_data / "comma2k19-example"
    frame_t = np.load(root / "global_pose" / "frame_times")
    frame_ecef = np.load(root / "global_pose" / "frame_positions")
    fix_t = np.load(root / "gnss" / "live_gnss_ublox" / "t")
    fix = np.load(root / "gnss" / "live_gnss_ublox" / "value")
    inside = (fix_t > frame_t[0]) & (fix_t < frame_t[-1])
    fix_t, fix = fix_t[inside], fix[inside]
    geo0 = geodetic_from_ecef(frame_ecef[0])[0]
    enu = LocalENU(*geo0)
    poses = enu.enu_from_ecef(frame_ecef)
    fixes = enu.enu_from_geodetic(fix[:, 0], fix[:, 1], fix[:, 4])
    at_fix = np.stack([np.interp(fix_t, frame_t, poses[:, d]) for d in range(3)], axis=1)
    horizontal = np.linalg.norm((fixes - at_fix)[:, :2], axis=1)
    travelled = np.linalg.norm(poses[-1] - poses[0])
    assert travelled > 500.0  # about a kilometre of I-280
    assert np.median(horizontal) < 3.0
    assert np.percentile(horizontal, 95) < 6.0
