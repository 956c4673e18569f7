import numpy as np
import pytest

from calibration.mounting import fit_ground_plane, robust_value, yaw_from_travel
from geometry.camera import mount_rotation, mount_transform
from geometry.transforms import se3_inverse, transform_points


@pytest.mark.parametrize(
    "height, pitch_deg, roll_deg", [(1.5, 2.0, -1.0), (1.2, -3.5, 1.5), (2.0, 4.0, 0.0)]
)
def test_plane_fit_recovers_a_known_height_pitch_and_roll(height, pitch_deg, roll_deg):
    rng = np.random.default_rng(0)
    T_ego_from_cam = mount_transform(height, np.radians(pitch_deg), np.radians(roll_deg), 0.01)
    road = np.column_stack(
        [rng.uniform(-6, 6, 3000), rng.uniform(3, 40, 3000), rng.normal(0, 0.02, 3000)]
    )  # depth noise on the road
    cars = np.column_stack(
        [rng.uniform(-6, 6, 1500), rng.uniform(5, 40, 1500), rng.uniform(0.3, 2.0, 1500)]
    )  # things standing on it
    pts = transform_points(se3_inverse(T_ego_from_cam), np.vstack([road, cars]))
    plane = fit_ground_plane(pts)
    assert plane.height == pytest.approx(height, abs=0.01)
    assert np.degrees(plane.pitch) == pytest.approx(pitch_deg, abs=0.1)
    assert np.degrees(plane.roll) == pytest.approx(roll_deg, abs=0.1)
    assert 0.55 < plane.inlier_fraction < 0.75


def test_plane_fit_refuses_degenerate_input():
    assert fit_ground_plane(np.zeros((2, 3))) is None
    assert fit_ground_plane(np.tile([[1.0, 2.0, 3.0]], (50, 1))) is None


@pytest.mark.parametrize("yaw_deg", [-2.0, 0.0, 1.5])
def test_yaw_from_the_direction_of_travel(yaw_deg):
    pitch, roll = np.radians(3.0), np.radians(-1.0)
    R_ego_from_cam = mount_rotation(pitch, roll, np.radians(yaw_deg))
    forward_cam = R_ego_from_cam.T @ [0.0, 1.0, 0.0]
    assert np.degrees(yaw_from_travel(2.5 * forward_cam, pitch, roll)) == pytest.approx(yaw_deg)


def test_robust_value_ignores_outliers():
    rv = robust_value(np.r_[np.full(20, 1.5) + np.linspace(-0.01, 0.01, 20), 9.0, -4.0, np.nan])
    assert rv.value == pytest.approx(1.5, abs=0.002)
    assert rv.spread < 0.02 and rv.count == 22
