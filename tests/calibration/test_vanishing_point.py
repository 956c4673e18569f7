import json

import cv2
import numpy as np
import pytest

from calibration.vanishing_point import camera_angles, segment_angles, vanishing_point
from geometry.camera import mount_transform, project_with, projection_image_from_ego
from geometry.transforms import se3_inverse
from model.inference import read_frames

W, H = 640, 400
K = np.array([[500.0, 0.0, W / 2 + 7], [0.0, 500.0, H / 2 - 5], [0.0, 0.0, 1.0]])


def _T_cam_from_ego(pitch_deg, yaw_deg, roll_deg=0.0):
    angles = np.radians([pitch_deg, roll_deg, yaw_deg])
    return se3_inverse(mount_transform(1.5, *angles))


def _road(pitch_deg, yaw_deg, roll_deg=0.0, lines=(-5.25, -1.75, 1.75, 5.25)) -> np.ndarray:
    """A dark frame with dashed white lines on a straight flat road, seen by ``K`` mounted
    with the given angles."""
    P = projection_image_from_ego(K, _T_cam_from_ego(pitch_deg, yaw_deg, roll_deg))
    image = np.full((H, W), 60, np.uint8)
    for x in lines:
        for y0 in np.arange(4.0, 60.0, 8.0):
            uv, _ = project_with(P, np.array([[x, y0, 0.0], [x, y0 + 3.0, 0.0]]))
            a, b = (tuple(int(np.round(c)) for c in p) for p in uv)
            cv2.line(image, a, b, 230, 3)
    return image


@pytest.mark.parametrize("pitch, yaw, roll", [(3.0, 1.5, 0.0), (-2.0, -1.0, 1.0), (0.0, 0.0, -1.5)])
def test_angles_of_the_driving_direction_round_trip(pitch, yaw, roll):
    P = projection_image_from_ego(K, _T_cam_from_ego(pitch, yaw, roll))
    uv, _ = project_with(P, np.array([[0.0, 1e7, 1.5]]))  # straight ahead, far away
    got = np.degrees(camera_angles(K, *uv[0], np.radians(roll)))
    assert got == pytest.approx([pitch, yaw], abs=1e-4)


@pytest.mark.parametrize("pitch, yaw", [(3.0, 1.5), (-2.0, -1.0), (4.0, -2.0)])
def test_a_drawn_road_gives_its_camera_pitch_and_yaw(pitch, yaw):
    vp = vanishing_point(_road(pitch, yaw), K)
    assert vp is not None and vp.segments >= 8
    got = np.degrees(camera_angles(K, vp.u, vp.v))
    assert got == pytest.approx([pitch, yaw], abs=0.25)
    level = np.degrees(camera_angles(K, K[0, 2], K[1, 2]))  # the guess without the image
    assert abs(got[0] - pitch) < 0.2 * abs(level[0] - pitch)


def test_frames_that_fix_no_point_give_none():
    rng = np.random.default_rng(0)
    assert vanishing_point(rng.integers(0, 255, (H, W), dtype=np.uint8), K) is None
    assert vanishing_point(np.full((H, W, 3), 90, np.uint8), K) is None
    # lines on one side only: they do not fix a point along them
    assert vanishing_point(_road(2.0, 0.0, lines=(1.75, 5.25)), K) is None


def test_a_simulated_drive_gives_its_pitch(town_drive):
    truth = json.loads((town_drive / "calibration.json").read_text())
    frames, _ = read_frames(town_drive / "video.mp4", every=4)
    K_true = np.array(truth["intrinsic"])
    got = segment_angles(frames, K_true, np.arange(len(frames)) * 0.4)
    assert len(got.pitch_deg) >= 0.5 * got.frames
    error = abs(got.pitch.value - truth["pitch_deg"])
    assert error < 0.3
    assert error < 0.1 * abs(truth["pitch_deg"])  # a level guess is |pitch| off (3.6 deg here)
