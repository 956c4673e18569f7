"""``/devices/{device_id}/camera``: a contributor gives the camera they know for one of their
devices (a chessboard calibration, a data sheet); their segments of that ``device_id`` then
use it instead of fitting one. The rules and queries are in ``segments.device_cameras``, the
camera file's format in ``geometry.camera_file`` (README.md, "The camera file")."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Body, Path, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session

from geometry.camera_file import CameraFileError
from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import SessionDep
from mapping_service.api.schemas import error_responses
from mapping_service.contributors.keys import allows
from mapping_service.core.errors import ApiError
from mapping_service.segments import device_cameras as cameras

router = APIRouter(tags=["devices"])
ERRORS = error_responses(400, 401, 403, 404, 422, 429)  # 400: a body that is not JSON
MAX_ID = 2**31 - 1
FORMAT = "the camera file's format: README.md, 'The camera file'"

DeviceId = Annotated[
    str, Path(min_length=1, max_length=cameras.MAX_DEVICE_ID, examples=["cam-7"],
              description="the `device_id` your segments are uploaded with")
]  # fmt: skip
ContributorId = Annotated[
    int | None, Query(ge=1, le=MAX_ID, description="`admin` keys only: the contributor whose "
                      "device it is (default: the key's own)")
]  # fmt: skip


class KnownCamera(BaseModel):
    """A camera in the calibration's own JSON form (what ``lanemap calibrate --json`` gives)."""

    fx: float = Field(gt=0, examples=[1000.0], description="focal length, px")
    fy: float = Field(gt=0, examples=[1000.0])
    cx: float = Field(examples=[960.0], description="principal point, px")
    cy: float = Field(examples=[540.0])
    width: int | None = Field(None, ge=1, examples=[1920], description="the image size the "
                              "numbers are for; a video of another size, same shape, scales "
                              "them (none: the video's own)")  # fmt: skip
    height: int | None = Field(None, ge=1, examples=[1080])
    camera_height_m: float = Field(gt=0, le=10, examples=[1.35], description="above the road")
    pitch_deg: float = Field(0.0, examples=[2.0], description="> 0 looks down at the road")
    roll_deg: float = Field(0.0, examples=[0.0], description="> 0 lowers the right side")
    yaw_deg: float = Field(0.0, examples=[0.0], description="> 0 looks left of straight ahead")
    distortion: list[float] | None = Field(
        None, min_length=1, max_length=2, examples=[[-0.21, 0.012]],
        description="radial lens distortion [k1] or [k1, k2] (Brown's model, normalised "
        "radii); the lane worker undistorts each frame with it (none: a pinhole)",
    )  # fmt: skip


class OpenLaneCamera(BaseModel):
    """A camera as the simulator's and OpenLane's ``calibration.json`` give it."""

    intrinsic: list[list[float]] = Field(
        min_length=3, max_length=3, description="K, 3x3 px",
        examples=[[[1000, 0, 960], [0, 1000, 540], [0, 0, 1]]],
    )  # fmt: skip
    extrinsic: list[list[float]] = Field(
        min_length=4, max_length=4, description="T_vehicle_from_cam, 4x4, both frames x "
        "forward, y left, z up; its z translation is the height above the road, m",
        examples=[[[1, 0, 0, 1.5], [0, 1, 0, 0], [0, 0, 1, 1.35], [0, 0, 0, 1]]],
    )  # fmt: skip
    width: int | None = Field(None, ge=1, examples=[1920])
    height: int | None = Field(None, ge=1, examples=[1080])
    distortion: list[float] | None = Field(None, min_length=1, max_length=2)


class DeviceCameraOut(BaseModel):
    contributor_id: int
    device_id: str
    camera: KnownCamera
    created_at: datetime
    updated_at: datetime


CAMERA_BODY = {
    "required": True,
    "description": f"a camera file's content, either form ({FORMAT}); other keys are ignored",
    "content": {
        "application/json": {
            "schema": {
                "anyOf": [KnownCamera.model_json_schema(), OpenLaneCamera.model_json_schema()]
            },
            "examples": {
                "calibration": {
                    "summary": "the calibration's own form",
                    "value": {
                        "fx": 1000.0,
                        "fy": 1000.0,
                        "cx": 960.0,
                        "cy": 540.0,
                        "width": 1920,
                        "height": 1080,
                        "camera_height_m": 1.35,
                        "pitch_deg": 2.0,
                        "roll_deg": 0.0,
                        "yaw_deg": 0.0,
                    },
                },
                "openlane": {
                    "summary": "an OpenLane-style calibration.json",
                    "value": {
                        "intrinsic": [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0, 0, 1]],
                        "extrinsic": [[1, 0, 0, 1.5], [0, 1, 0, 0], [0, 0, 1, 1.35], [0, 0, 0, 1]],
                        "width": 1920,
                        "height": 1080,
                    },
                },
            },
        }
    },
}


def _owner(request: Request, session: Session, contributor_id: int | None, device_id: str) -> int:
    """Whose device it is: the key's own contributor, or (``admin`` keys) the one named; a
    device id that cannot be stored (control characters, NUL) is a 422 on every method."""
    who = require_contributor(request, session)
    try:
        cameras.check_device_id(device_id)
    except cameras.DeviceCameraError as err:
        raise ApiError(422, str(err), err.field) from None
    if contributor_id is None or contributor_id == who.id:
        return who.id
    if not allows(who, "admin"):
        raise ApiError(
            403, "only an admin key may name another contributor's device", "contributor_id"
        )
    return contributor_id


def _out(row) -> DeviceCameraOut:
    return DeviceCameraOut(
        contributor_id=row.contributor_id, device_id=row.device_id, camera=row.camera,
        created_at=row.created_at, updated_at=row.updated_at,
    )  # fmt: skip


def _missing(device_id: str) -> ApiError:
    return ApiError(404, f"no known camera for the device {device_id!r}", "device_id")


@router.put(
    "/devices/{device_id}/camera", response_model=DeviceCameraOut, responses=ERRORS,
    summary="give the camera of one of your devices; its segments then use it",
    description="The device's segments calibrated from now on take this camera (scaled to "
    "their video where it gives another `width`/`height` of the same shape) instead of "
    "fitting one, so even a drive that never turns gets its lanes; their intrinsics say "
    f"`camera_source: known`. Replaces the one before. {FORMAT}. A bad camera is a 422 "
    "whose `field` names the key at fault.",
    openapi_extra={"requestBody": CAMERA_BODY},
)  # fmt: skip
def put_device_camera(
    device_id: DeviceId,
    request: Request,
    session: SessionDep,
    camera: Annotated[dict[str, Any], Body()],
    contributor_id: ContributorId = None,
) -> DeviceCameraOut:
    owner = _owner(request, session, contributor_id, device_id)
    try:
        row = cameras.set_camera(session, owner, device_id, camera)
    except CameraFileError as err:
        raise ApiError(422, str(err), err.key) from None
    except cameras.DeviceCameraError as err:
        code = 404 if err.field == "contributor_id" else 422
        raise ApiError(code, str(err), err.field) from None
    return _out(row)


@router.get(
    "/devices/{device_id}/camera", response_model=DeviceCameraOut, responses=ERRORS,
    summary="the known camera of one of your devices",
)  # fmt: skip
def get_device_camera(
    device_id: DeviceId, request: Request, session: SessionDep, contributor_id: ContributorId = None
) -> DeviceCameraOut:
    row = cameras.get_camera(
        session, _owner(request, session, contributor_id, device_id), device_id
    )
    if row is None:
        raise _missing(device_id)
    return _out(row)


@router.delete(
    "/devices/{device_id}/camera", status_code=204, response_class=Response, responses=ERRORS,
    summary="forget the known camera of one of your devices",
    description="Segments calibrated with it keep it; later ones are fitted again (a known "
    "camera is never borrowed as a fit by the device's other segments).",
)  # fmt: skip
def delete_device_camera(
    device_id: DeviceId, request: Request, session: SessionDep, contributor_id: ContributorId = None
) -> Response:
    owner = _owner(request, session, contributor_id, device_id)
    if not cameras.delete_camera(session, owner, device_id):
        raise _missing(device_id)
    return Response(status_code=204)
