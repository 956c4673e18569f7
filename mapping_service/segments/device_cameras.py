"""Known cameras, one per contributor and device: a camera its owner knows (a chessboard
calibration, a data sheet) for one of their ``device_id`` s. The calibration stage gives that
device's segments this camera instead of fitting one, so a segment that never turns enough
to fit a focal length still gets its lanes. The rules (what a device id and a camera may be,
how a camera fits a video of another size) and the queries; the camera file's format is
``geometry.camera_file``'s (README.md, "The camera file")."""

from __future__ import annotations

from sqlalchemy import delete, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from calibration.segment_calibration import Verdict
from geometry.camera_file import camera_json
from mapping_service.core.names import unprintable
from mapping_service.core.tables import Contributor, DeviceCamera, utcnow

MAX_DEVICE_ID = 200
#: How far a video's aspect ratio may be from its camera's and the camera still be scaled to
#: it (encoders round sizes to even pixels: 1920x1080 becomes 854x480).
ASPECT_TOLERANCE = 0.01
#: ``camera_source`` of a calibration that is a device's known camera.
SOURCE = "known"  # camera_source of a calibration that is the device's known camera


class DeviceCameraError(ValueError):
    """A device id or a camera that cannot be stored or used; ``field`` names what is wrong."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


def check_device_id(device_id: str) -> None:
    if not 0 < len(device_id) <= MAX_DEVICE_ID:
        raise DeviceCameraError(f"a device id has 1 to {MAX_DEVICE_ID} characters", "device_id")
    if problem := unprintable(device_id):
        raise DeviceCameraError(f"the device id {problem}", "device_id")


def get_camera(session: Session, contributor_id: int, device_id: str) -> DeviceCamera | None:
    return session.scalar(
        select(DeviceCamera).where(
            DeviceCamera.contributor_id == contributor_id, DeviceCamera.device_id == device_id
        )
    )


def set_camera(
    session: Session, contributor_id: int, device_id: str, data: dict, source: str = "camera"
) -> DeviceCamera:
    """Stores the camera file's content ``data`` (either form) as the device's camera, in the
    calibration's JSON form, replacing the one before. Raises ``CameraFileError`` (with the
    key at fault) for a bad camera, ``DeviceCameraError`` for a bad device id or contributor."""
    check_device_id(device_id)
    camera = camera_json(data, source)
    if session.get(Contributor, contributor_id) is None:
        raise DeviceCameraError(f"no contributor {contributor_id}", "contributor_id")
    now = utcnow()
    row = get_camera(session, contributor_id, device_id)
    if row is None:
        row = DeviceCamera(
            contributor_id=contributor_id, device_id=device_id, camera=camera, created_at=now,
            updated_at=now,
        )  # fmt: skip
        try:
            with session.begin_nested():
                session.add(row)
            return row
        except IntegrityError:  # the same device's camera set at the same moment: replace it
            row = get_camera(session, contributor_id, device_id)
            if row is None:
                raise
    row.camera, row.updated_at = camera, now
    session.flush()
    return row


def delete_camera(session: Session, contributor_id: int, device_id: str) -> bool:
    """Forgets the device's camera; False if it had none. Segments calibrated with it keep it."""
    done = session.execute(
        delete(DeviceCamera).where(
            DeviceCamera.contributor_id == contributor_id, DeviceCamera.device_id == device_id
        )
    )
    return done.rowcount > 0


def at_video_size(camera: dict, width: int, height: int) -> dict:
    """The stored ``camera`` for a video of ``width`` x ``height``: scaled where the camera is
    for another image size of the same shape (a camera without a size is taken to be the
    video's). Raises ``DeviceCameraError`` where the shapes differ (a crop, or another mode
    of the camera) or the principal point falls outside the video."""
    w0, h0 = camera.get("width") or width, camera.get("height") or height
    sx, sy = width / w0, height / h0
    if abs(sx / sy - 1.0) > ASPECT_TOLERANCE:
        raise DeviceCameraError(
            f"the device's known camera is for {w0}x{h0} images (aspect {w0 / h0:.3f}) and "
            f"the video is {width}x{height} ({width / height:.3f}): it cannot be scaled to a "
            "video of another shape; set the camera of this video's size "
            "(PUT /devices/{device_id}/camera)",
            "camera",
        )
    out = {
        **camera, "fx": camera["fx"] * sx, "fy": camera["fy"] * sy, "cx": camera["cx"] * sx,
        "cy": camera["cy"] * sy, "width": width, "height": height,
    }  # fmt: skip
    if not (0 <= out["cx"] <= width and 0 <= out["cy"] <= height):
        raise DeviceCameraError(
            f"the device's known camera has its principal point ({out['cx']:g}, "
            f"{out['cy']:g}) outside the {width}x{height} video: give the camera's image size "
            "(width, height)",
            "camera",
        )
    return out


def calibration_of(camera: dict, width: int, height: int, rz_min: float) -> dict:
    """A segment's calibration (``SegmentCalibration.to_json()``'s keys) that is the device's
    known ``camera`` at the video's size, with ``camera_source`` ``device``: nothing fitted,
    so no pairs, no residual and no spreads."""
    cam = at_video_size(camera, width, height)
    fx, fy, cx, cy = cam["fx"], cam["fy"], cam["cx"], cam["cy"]
    out = {
        "verdict": str(Verdict.CALIBRATED), "width": width, "height": height,
        "fx": fx, "fy": fy, "cx": cx, "cy": cy,
        "K": [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
        "rz_min": rz_min, "frames_used": 0, "frames_total": 0, "max_abs_rz": None,
        "residual": None, "focal_interval": None,
    }  # fmt: skip
    for name in ("camera_height_m", "pitch_deg", "roll_deg", "yaw_deg"):
        out[name], out[f"{name}_spread"] = cam[name], None
    if cam.get("distortion"):  # radial coefficients of normalised radii: no scaling
        out["distortion"] = cam["distortion"]
    return {**out, "camera_source": SOURCE}
