"""The road plane from the flow of road points of a straight pair: exact synthetic geometry
with pixel noise and off-road points."""

import numpy as np
import pytest

from calibration.road_flow import plane_inliers, road_plane, road_tracks
from geometry.camera import PinholeCamera, mount_transform
from geometry.transforms import se3_inverse, transform_points

CAMERA = PinholeCamera(420.0, 420.0, 240.0, 160.0, 480, 320)


def straight_pair(height, pitch_deg, roll_deg, outliers=0.0, noise_px=0.1, seed=0):
    """Road points 4-25 m ahead seen before and after driving 1.2 m straight on; a fraction
    ``outliers`` of the tracks are points 1-3 m above the road (cars, posts)."""
    rng = np.random.default_rng(seed)
    T_ego_from_cam = mount_transform(height, np.radians(pitch_deg), np.radians(roll_deg), 0.0)
    n = 300
    ground = np.column_stack(
        [rng.uniform(-4, 4, n), rng.uniform(4, 25, n), np.zeros(n)]
    )  # ego frame: x right, y forward, z up
    lifted = rng.random(n) < outliers
    ground[lifted, 2] = rng.uniform(1.0, 3.0, lifted.sum())
    T_cam_from_ego = se3_inverse(T_ego_from_cam)
    moved = ground - [0.0, 1.2, 0.0]  # the ego frame 1.2 m further on
    target, _ = CAMERA.project(transform_points(T_cam_from_ego, ground))
    source, _ = CAMERA.project(transform_points(T_cam_from_ego, moved))
    travel = T_cam_from_ego[:3, :3] @ np.array([0.0, 1.2, 0.0])
    ok = CAMERA.in_image(target) & CAMERA.in_image(source)
    noise = rng.normal(0.0, noise_px, (2, ok.sum(), 2))
    return target[ok] + noise[0], source[ok] + noise[1], travel, lifted[ok]


@pytest.mark.parametrize(("height", "pitch", "roll"), [(1.5, 2.0, 0.0), (1.9, -1.5, 1.0)])
def test_the_road_plane_gives_height_pitch_and_roll(height, pitch, roll):
    target, source, travel, _ = straight_pair(height, pitch, roll)
    plane = road_plane(target, source, CAMERA, travel)
    assert plane.height == pytest.approx(height, rel=0.01)
    assert np.degrees(plane.pitch) == pytest.approx(pitch, abs=0.1)
    assert np.degrees(plane.roll) == pytest.approx(roll, abs=0.2)


def test_off_road_points_are_rejected():
    target, source, travel, lifted = straight_pair(1.6, 1.0, 0.5, outliers=0.3)
    inliers = plane_inliers(target, source)
    assert (inliers & lifted).sum() < 0.05 * lifted.sum()
    assert inliers[~lifted].mean() > 0.9
    assert road_plane(target, source, CAMERA, travel).height == pytest.approx(1.6, rel=0.02)


def test_too_few_tracks_give_no_plane_and_the_road_region_is_below_the_horizon():
    target, source, travel, _ = straight_pair(1.6, 1.0, 0.0)
    assert road_plane(target[:6], source[:6], CAMERA, travel) is None
    sky = np.array([[240.0, 40.0], [240.0, 300.0], [10.0, 300.0]])
    assert road_tracks(sky, np.array([240.0, 150.0]), 480, 320).tolist() == [
        False,
        True,
        False,
    ]
