"""A known camera as a JSON file: either a simulator/OpenLane-style ``calibration.json``
(``intrinsic`` and ``extrinsic``) or a calibration's own JSON (``fx, fy, cx, cy`` and the mount:
``camera_height_m``, ``pitch_deg``, ``roll_deg``, ``yaw_deg``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geometry.camera import mount_transform
from geometry.openlane import ego_from_openlane_extrinsic
from geometry.transforms import se3_inverse


class CameraFileError(ValueError):
    """The camera file cannot be read; the message says why."""


@dataclass(frozen=True)
class Camera:
    K: np.ndarray  # (3, 3) pixels of the video
    T_cam_from_ego: np.ndarray  # (4, 4)


def read_camera(path: Path) -> Camera:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CameraFileError(f"{path}: no such file") from None
    except json.JSONDecodeError as e:
        raise CameraFileError(f"{path}: not JSON ({e})") from None
    return camera_from_json(data, str(path))


def camera_from_json(data: dict, source: str = "camera") -> Camera:
    """A camera from a ``calibration.json`` dict or ``SegmentCalibration.to_json()``."""
    if "intrinsic" not in data and data.get("fx") is None:
        raise CameraFileError(
            f"{source}: the calibration has no focal length ({data.get('verdict')})"
        )
    try:
        if "intrinsic" in data:
            K = np.asarray(data["intrinsic"], dtype=float).reshape(3, 3)
            T_ego_from_cam = ego_from_openlane_extrinsic(np.asarray(data["extrinsic"], float))
        else:
            K = np.array([[data["fx"], 0, data["cx"]], [0, data["fy"], data["cy"]], [0, 0, 1.0]])
            angles = (np.radians(data.get(k) or 0.0) for k in ("pitch_deg", "roll_deg", "yaw_deg"))
            T_ego_from_cam = mount_transform(float(data["camera_height_m"]), *angles)
    except (KeyError, TypeError, ValueError) as e:
        raise CameraFileError(f"{source}: not a camera file ({e!r})") from None
    return Camera(K, se3_inverse(T_ego_from_cam))
