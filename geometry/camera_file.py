"""A known camera as a JSON file: either a simulator/OpenLane-style ``calibration.json``
(``intrinsic`` and ``extrinsic``) or a calibration's own JSON (``fx, fy, cx, cy`` and the mount:
``camera_height_m``, ``pitch_deg``, ``roll_deg``, ``yaw_deg``). Both forms are described, with
an example each, in README.md, "The camera file".

``camera_from_json`` checks what a user can get wrong (a focal length that is not positive, a
number that is not finite, a principal point outside the image, a height that is not above
the road) and says which key is at fault; ``camera_json`` gives either form as the
calibration's own JSON. Radial lens distortion is read from ``distortion`` (``[k1]`` or
``[k1, k2]``, Brown's model as the simulator writes it); without it the camera is a pinhole."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geometry.camera import mount_transform
from geometry.frames import R_EGO_FROM_LEVEL_CAM
from geometry.json_file import read_json
from geometry.openlane import ego_from_openlane_extrinsic
from geometry.transforms import se3_inverse

#: The highest camera mount believed (m above the road): a bus, a lorry's cab roof.
MAX_HEIGHT_M = 10.0
#: How far an ``extrinsic``'s rotation may be from orthonormal (files round their numbers).
ROTATION_TOLERANCE = 1e-3
#: The keys of a camera in the calibration's own JSON form, as ``camera_json`` gives them.
CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "camera_height_m", "pitch_deg",
               "roll_deg", "yaw_deg")  # fmt: skip


#: Far past any camera's focal length or image side, in pixels: a bound keeps every product
#: and scaling of them finite.
MAX_PIXELS = 1e6


class CameraFileError(ValueError):
    """The camera file cannot be read; the message says why, ``key`` names the key at fault."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Camera:
    K: np.ndarray  # (3, 3) pixels of the video
    T_cam_from_ego: np.ndarray  # (4, 4)
    width: int | None = None  # the image size K is for, where the file gives it
    height: int | None = None
    distortion: tuple[float, float] = (0.0, 0.0)  # radial k1, k2; zeros: a pinhole


def read_camera(path: Path) -> Camera:
    return camera_from_json(read_json(path, CameraFileError), str(path))


def camera_from_json(data: dict, source: str = "camera") -> Camera:
    """A camera from a ``calibration.json`` dict or ``SegmentCalibration.to_json()``; raises
    ``CameraFileError`` naming the key at fault."""
    if not isinstance(data, dict):
        raise CameraFileError(f"{source}: a camera file is a JSON object, not {_kind(data)}")
    if "intrinsic" not in data and data.get("fx") is None:
        if "fx" in data or "verdict" in data:  # a calibration that found no focal length
            raise CameraFileError(
                f"{source}: the calibration has no focal length ({data.get('verdict')})", "fx"
            )
        raise CameraFileError(
            f"{source}: fx: missing (a camera file gives either 'intrinsic' and 'extrinsic', "
            "or 'fx', 'fy', 'cx', 'cy' and 'camera_height_m')",
            "fx",
        )
    width, height = _image_size(data, source)
    if "intrinsic" in data:
        K = _matrix(data, "intrinsic", 3, source)
        E = _matrix(data, "extrinsic", 4, source)
        _check_intrinsic(K, source)
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        names = ("intrinsic[0][0]", "intrinsic[1][1]", "intrinsic[0][2]", "intrinsic[1][2]")
        _check_extrinsic(E, source)
        T_ego_from_cam = ego_from_openlane_extrinsic(E)
    else:
        names = ("fx", "fy", "cx", "cy")
        fx, fy, cx, cy = (_number(data, k, source) for k in names)
        metres = _number(data, "camera_height_m", source)
        _check_height(metres, "camera_height_m", source)
        angles = (
            _number(data, k, source, default=0.0) for k in ("pitch_deg", "roll_deg", "yaw_deg")
        )
        T_ego_from_cam = mount_transform(metres, *(math.radians(a) for a in angles))
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    for name, f in zip(names[:2], (fx, fy)):
        if not 0 < f <= MAX_PIXELS:
            raise CameraFileError(
                f"{source}: {name}: a focal length lies in (0, {MAX_PIXELS:g}] px, not {f:g}", name
            )
    for name, c, size, side in zip(names[2:], (cx, cy), (width, height), ("width", "height")):
        if size is not None and not 0 <= c <= size:
            raise CameraFileError(
                f"{source}: {name}: the principal point ({c:g}) lies outside the image "
                f"(0 to its {side} {size} px)",
                name,
            )
    return Camera(K, se3_inverse(T_ego_from_cam), width, height, _distortion(data, source))


def camera_json(data: dict, source: str = "camera") -> dict:
    """The camera of a camera file (either form) in the calibration's own JSON form, the keys
    of ``CAMERA_KEYS`` (``width``/``height`` None where the file gives no image size) and,
    for a lens with radial distortion, ``distortion`` ``[k1, k2]``;
    raises ``CameraFileError`` as ``camera_from_json`` does."""
    cam = camera_from_json(data, source)
    if "intrinsic" in data:
        T = ego_from_openlane_extrinsic(np.asarray(data["extrinsic"], dtype=float))
        pitch, roll, yaw = (a + 0.0 for a in mount_angles(T[:3, :3]))  # no -0.0
        metres = float(T[2, 3])
    else:
        metres = float(data["camera_height_m"])
        pitch, roll, yaw = (float(data.get(k) or 0.0) for k in ("pitch_deg", "roll_deg", "yaw_deg"))
    K = cam.K
    lens = {"distortion": [float(k) for k in cam.distortion]} if any(cam.distortion) else {}
    return {
        "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
        "width": cam.width, "height": cam.height, "camera_height_m": metres,
        "pitch_deg": pitch, "roll_deg": roll, "yaw_deg": yaw, **lens,
    }  # fmt: skip


def mount_angles(R_ego_from_cam: np.ndarray) -> tuple[float, float, float]:
    """``(pitch, roll, yaw)`` in degrees of a mount rotation: the inverse of
    ``geometry.camera.mount_rotation`` (``R = rot_z(yaw) rot_x(-pitch) rot_y(roll) R0``)."""
    M = np.asarray(R_ego_from_cam, dtype=float) @ R_EGO_FROM_LEVEL_CAM.T
    pitch = -math.asin(max(-1.0, min(1.0, M[2, 1])))
    roll = math.atan2(-M[2, 0], M[2, 2])
    yaw = math.atan2(-M[0, 1], M[1, 1])
    return math.degrees(pitch), math.degrees(roll), math.degrees(yaw)


def _kind(value) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}
    return "null" if value is None else names.get(type(value), "a number")


def _number(data: dict, key: str, source: str, default: float | None = None) -> float:
    value = data.get(key)
    if value is None:
        if default is not None:
            return default
        raise CameraFileError(f"{source}: {key}: missing", key)
    return _finite(value, key, source)


def _finite(value, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise CameraFileError(f"{source}: {key}: expected a number, not {_kind(value)}", key)
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        shown = "a number this large" if isinstance(value, numbers.Integral) else str(value)
        raise CameraFileError(f"{source}: {key}: expected a finite number, not {shown}", key)
    return out


#: Past any real lens's radial coefficient (wide-angle dashcams: k1 about -0.1 to -0.4).
MAX_DISTORTION = 5.0


def _distortion(data: dict, source: str) -> tuple[float, float]:
    value = data.get("distortion")
    if value is None:
        return (0.0, 0.0)
    if not isinstance(value, list) or not 1 <= len(value) <= 2:
        raise CameraFileError(
            f"{source}: distortion: expected [k1] or [k1, k2] (radial), not {_kind(value)}"
            + (f" of {len(value)}" if isinstance(value, list) else ""),
            "distortion",
        )
    try:
        k = [_finite(v, "distortion", source) for v in value]
    except CameraFileError as err:
        raise CameraFileError(str(err), "distortion") from None
    if any(abs(v) > MAX_DISTORTION for v in k):
        raise CameraFileError(
            f"{source}: distortion: a radial coefficient lies within +-{MAX_DISTORTION:g}, "
            f"not {max(k, key=abs):g}",
            "distortion",
        )
    return (k[0], k[1] if len(k) > 1 else 0.0)


def _image_size(data: dict, source: str) -> tuple[int | None, int | None]:
    size = {}
    for key in ("width", "height"):
        value = data.get(key)
        if value is None:
            continue
        v = _finite(value, key, source)
        if v != int(v) or not 1 <= v <= MAX_PIXELS:
            raise CameraFileError(
                f"{source}: {key}: the image's size is a whole number of pixels, 1 to "
                f"{MAX_PIXELS:g}, "
                f"not {value}",
                key,
            )
        size[key] = int(v)
    if len(size) == 1:
        missing = "height" if "width" in size else "width"
        raise CameraFileError(
            f"{source}: {missing}: missing (the image size is both width and height, or neither)",
            missing,
        )
    return size.get("width"), size.get("height")


def _matrix(data: dict, key: str, n: int, source: str) -> np.ndarray:
    rows = data.get(key)
    if (
        not isinstance(rows, list)
        or len(rows) != n
        or not all(isinstance(r, list) and len(r) == n for r in rows)
    ):
        raise CameraFileError(f"{source}: {key}: expected {n} rows of {n} numbers", key)
    return np.array(
        [
            [_finite(v, f"{key}[{i}][{j}]", source) for j, v in enumerate(r)]
            for i, r in enumerate(rows)
        ]
    )


def _check_intrinsic(K: np.ndarray, source: str) -> None:
    for (i, j), want in {(0, 1): 0.0, (1, 0): 0.0, (2, 0): 0.0, (2, 1): 0.0, (2, 2): 1.0}.items():
        if abs(K[i, j] - want) > 1e-9 * max(1.0, abs(K[0, 0])):
            what = "the pinhole model has no skew" if (i, j) == (0, 1) else "its last row is 0 0 1"
            key = f"intrinsic[{i}][{j}]"
            raise CameraFileError(f"{source}: {key}: expected {want:g} ({what})", key)


def _check_extrinsic(E: np.ndarray, source: str) -> None:
    R = E[:3, :3]
    if (
        np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOLERANCE
        or np.linalg.det(R) <= 0
        or np.abs(E[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9
    ):
        raise CameraFileError(
            f"{source}: extrinsic: not a rigid transform (its top-left 3x3 must be a rotation "
            "and its last row 0 0 0 1)",
            "extrinsic",
        )
    _check_height(float(E[2, 3]), "extrinsic[2][3]", source)


def _check_height(metres: float, key: str, source: str) -> None:
    if not 0 < metres <= MAX_HEIGHT_M:
        raise CameraFileError(
            f"{source}: {key}: the camera's height above the road is more than 0 and at most "
            f"{MAX_HEIGHT_M:g} m, not {metres:g}",
            key,
        )
