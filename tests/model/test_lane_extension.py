import numpy as np
import pytest

from geometry.camera import mount_transform, project_with, projection_image_from_ego
from geometry.transforms import se3_inverse
from model.lane_decode import DetectedLane
from model.lane_extension import NEAR_M, extended_to_frame

W, H = 640, 400
K = np.array([[500.0, 0.0, W / 2], [0.0, 500.0, H / 2], [0.0, 0.0, 1.0]])
T = se3_inverse(mount_transform(1.5, 0.0, 0.0, 0.0))  # level, 1.5 m up
# The frame's bottom row sees the road 1.5 * 500 / 200 = 3.75 m ahead.
BOTTOM_M = 1.5 * 500.0 / (H / 2)


def _lane(x0: float, slope: float, y0: float = 10.0) -> DetectedLane:
    y = np.arange(y0, 60.0, 5.0)
    return DetectedLane(np.stack([x0 + slope * y, y, np.zeros_like(y)], 1), 1, 0.9)


def test_a_lane_is_carried_straight_to_the_bottom_of_the_frame():
    lane = _lane(1.8, 0.02)
    (out,) = extended_to_frame([lane], K, T, W, H)
    pts = out.points
    assert pts[0, 1] == pytest.approx(BOTTOM_M, abs=1.0) and pts[0, 1] >= BOTTOM_M
    assert np.all(np.diff(pts[:, 1]) > 0)
    assert np.allclose(pts[:, 0], 1.8 + 0.02 * pts[:, 1]) and np.allclose(pts[:, 2], 0.0)
    uv, _ = project_with(projection_image_from_ego(K, T), pts)
    assert (uv[:, 1] < H).all()
    assert np.array_equal(pts[-len(lane.points) :], lane.points)  # the lane itself untouched


def test_a_lane_stops_where_it_leaves_the_frame_sideways():
    # 9 m to the side leaves a 640 px frame (half-width 320 px at f = 500) nearer than 14 m.
    (out,) = extended_to_frame([_lane(9.0, 0.0, y0=20.0)], K, T, W, H)
    assert 14.0 <= out.points[0, 1] < 20.0
    uv, _ = project_with(projection_image_from_ego(K, T), out.points)
    assert (uv[:, 0] < W).all()


def test_a_lane_that_already_starts_near_the_car_is_left_alone():
    lane = _lane(-1.8, 0.0, y0=NEAR_M)
    (out,) = extended_to_frame([lane], K, T, W, H)
    assert np.array_equal(out.points, lane.points)
