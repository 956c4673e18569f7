"""The camera file: both forms give the same camera, the OpenLane form comes back in the
calibration's own form unchanged in meaning, and a mistake names its key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry.camera import mount_rotation, mount_transform
from geometry.camera_file import CameraFileError, camera_from_json, camera_json, mount_angles
from geometry.openlane import openlane_extrinsic_from_ego


@pytest.mark.parametrize("pitch, roll, yaw", [(0, 0, 0), (3.1, -1.2, 2.5), (-20, 35, -170)])
def test_mount_angles_invert_the_mount_rotation(pitch, roll, yaw):
    R = mount_rotation(*(math.radians(a) for a in (pitch, roll, yaw)))
    assert mount_angles(R) == pytest.approx((pitch, roll, yaw), abs=1e-9)


def test_the_openlane_form_is_the_same_camera_in_the_calibrations_form():
    T = mount_transform(1.42, math.radians(3.1), math.radians(-1.2), math.radians(2.5))
    K = [[600.0, 0.0, 240.0], [0.0, 610.0, 160.0], [0.0, 0.0, 1.0]]
    openlane = {"intrinsic": K, "extrinsic": openlane_extrinsic_from_ego(T, 1.5).tolist(),
                "width": 480, "height": 320, "distortion": [0.1, 0.0]}  # fmt: skip
    own = camera_json(openlane)
    assert {k: v for k, v in own.items() if k != "distortion"} == pytest.approx(
        {"fx": 600.0, "fy": 610.0, "cx": 240.0, "cy": 160.0, "width": 480, "height": 320,
         "camera_height_m": 1.42, "pitch_deg": 3.1, "roll_deg": -1.2, "yaw_deg": 2.5}
    )  # fmt: skip
    assert own["distortion"] == [0.1, 0.0]  # the lens is kept
    a, b = camera_from_json(openlane), camera_from_json(own)
    assert np.allclose(a.K, b.K) and np.allclose(a.T_cam_from_ego, b.T_cam_from_ego, atol=1e-12)
    assert (b.width, b.height) == (480, 320) and a.distortion == b.distortion == (0.1, 0.0)
    assert camera_json(own) == own  # the calibration's form is kept as given


def test_a_calibration_without_a_focal_length_says_so():
    with pytest.raises(CameraFileError, match="no focal length") as err:
        camera_from_json({"verdict": "insufficient_rotation", "fx": None, "cx": 1.0})
    assert err.value.key == "fx"


@pytest.mark.parametrize(
    "change, key",
    [({"fx": 10**400}, "fx"), ({"roll_deg": "1"}, "roll_deg"), ({"width": 0}, "width"),
     ({"cy": -1.0}, "cy"), ({"camera_height_m": None}, "camera_height_m"),
     ({"distortion": 0.1}, "distortion"), ({"distortion": [0.1, 0, 0, 0, 0]}, "distortion"),
     ({"distortion": [-40.0]}, "distortion")],
)  # fmt: skip
def test_a_mistake_names_its_key(change, key):
    good = {"fx": 500.0, "fy": 500.0, "cx": 240.0, "cy": 160.0, "width": 480, "height": 320,
            "camera_height_m": 1.4}  # fmt: skip
    camera_from_json(good)
    with pytest.raises(CameraFileError) as err:
        camera_from_json({**good, **change}, "cam.json")
    assert err.value.key == key and str(err.value).startswith(f"cam.json: {key}: ")


def test_a_lens_distortion_is_read_and_a_camera_without_one_is_a_pinhole():
    good = {"fx": 500.0, "fy": 500.0, "cx": 240.0, "cy": 160.0, "camera_height_m": 1.4}
    assert camera_from_json(good).distortion == (0.0, 0.0)
    assert camera_from_json({**good, "distortion": [-0.2]}).distortion == (-0.2, 0.0)
    assert camera_from_json({**good, "distortion": [-0.2, 0.03]}).distortion == (-0.2, 0.03)
