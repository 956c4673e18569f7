import numpy as np
import pytest

from geometry.camera import (
    PinholeCamera,
    mount_rotation,
    mount_transform,
    project_with,
    projection_image_from_ego,
)
from geometry.transforms import se3_inverse, transform_points

CAM = PinholeCamera(fx=500.0, fy=480.0, cx=320.0, cy=240.0, width=640, height=480)


def test_project_golden():
    uv, depth = CAM.project(np.array([[1.0, -0.5, 10.0]]))
    np.testing.assert_allclose(uv, [[370.0, 216.0]])
    assert depth[0] == 10.0
    uv_behind, _ = CAM.project(np.array([[0.0, 0.0, -1.0]]))
    assert np.isnan(uv_behind).all()


def test_backproject_round_trip():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-5, 5, 50), rng.uniform(-2, 2, 50), rng.uniform(1, 80, 50)])
    uv, depth = CAM.project(pts)
    np.testing.assert_allclose(CAM.backproject(uv, depth), pts, atol=1e-9)


def test_rays_pass_through_pixel_centres():
    rays = CAM.rays()
    assert rays.shape == (480, 640, 3)
    uv, _ = CAM.project(rays[10, 20][None])
    np.testing.assert_allclose(uv, [[20.5, 10.5]])


def test_scaling_and_cropping_move_pixels_consistently():
    p = np.array([[2.0, 1.0, 12.0]])
    uv, _ = CAM.project(p)
    half = CAM.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    np.testing.assert_allclose(half.project(p)[0], uv * 0.5)
    crop = CAM.cropped(100, 40, 400, 300)
    np.testing.assert_allclose(crop.project(p)[0], uv - [100, 40])
    np.testing.assert_allclose(CAM.resized(480, 320).project(p)[0], uv * [0.75, 320 / 480])
    assert PinholeCamera.from_K(CAM.K, 640, 480) == CAM


def test_mount_angles_mean_what_they_say():
    level = mount_rotation(0.0, 0.0, 0.0)
    np.testing.assert_allclose(level @ [0, 0, 1], [0, 1, 0], atol=1e-12)  # looks forward
    np.testing.assert_allclose(level @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # image down = down
    down = mount_rotation(np.radians(5.0), 0.0, 0.0) @ [0, 0, 1]
    assert down[2] < 0 and abs(np.degrees(np.arcsin(-down[2])) - 5.0) < 1e-9
    left = mount_rotation(0.0, 0.0, np.radians(3.0)) @ [0, 0, 1]
    assert left[0] < 0
    right_side = mount_rotation(0.0, np.radians(2.0), 0.0) @ [1, 0, 0]
    assert right_side[2] < 0  # positive roll lowers the camera's right side


def test_projection_from_ego_matches_camera_projection():
    T_ego_from_cam = mount_transform(1.5, np.radians(3.0), np.radians(-1.0), np.radians(1.0))
    T_cam_from_ego = se3_inverse(T_ego_from_cam)
    pts_ego = np.array([[1.8, 10.0, 0.0], [-3.5, 40.0, 0.3], [0.0, 5.0, 0.0]])
    P = projection_image_from_ego(CAM.K, T_cam_from_ego)
    uv, depth = project_with(P, pts_ego)
    uv_ref, depth_ref = CAM.project(transform_points(T_cam_from_ego, pts_ego))
    np.testing.assert_allclose(uv, uv_ref, atol=1e-9)
    np.testing.assert_allclose(depth, depth_ref, atol=1e-9)
    # The ground point straight ahead projects below the principal point for a level horizon.
    assert uv[2, 1] > CAM.cy


def test_in_image():
    mask = CAM.in_image(np.array([[0.0, 0.0], [639.9, 479.9], [640.0, 10.0], [-0.1, 5.0]]))
    assert mask.tolist() == [True, True, False, False]


@pytest.mark.parametrize("scale", [0.25, 2.0])
def test_scaled_keeps_field_of_view(scale):
    s = CAM.scaled(scale)
    assert s.fx / s.width == pytest.approx(CAM.fx / CAM.width)
