"""What the API answers, as pydantic models (apart from the ORM models)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, Field, field_validator

from mapping_service.core.names import unprintable
from mapping_service.segments.status import Status


class ErrorBody(BaseModel):
    error: str = Field(examples=["bad_request"])
    field: str | None = Field(None, examples=["gps"])
    message: str = Field(examples=["gps: the fixes' times are not increasing (row 12)"])


def error_responses(*codes: int) -> dict:
    """The OpenAPI ``responses`` of a route's error answers (all ``ErrorBody``)."""
    return {c: {"model": ErrorBody} for c in codes}


class Progress(BaseModel):
    done: int = Field(examples=[120])
    total: int = Field(examples=[600])


class SegmentAccepted(BaseModel):
    id: str = Field(examples=["3f2c9a7e5b1d4c8fa0e6d2b7c9f1a3e5"])
    status: str = Field(examples=["uploaded"])
    status_url: str = Field(examples=["/segments/3f2c9a7e5b1d4c8fa0e6d2b7c9f1a3e5"])
    duplicate: bool = Field(False, description="the same upload was accepted before")


class SegmentStatus(BaseModel):
    id: str
    status: Status
    progress: Progress
    device_id: str | None
    recorded_at: datetime | None
    frames: int
    fps: float
    width: int
    height: int
    duration_s: float
    attempts: int = Field(
        description="how many times the current (or last) stage was started: more than 1 "
        "after a worker stopped in its middle and the stage began again"
    )
    error: str | None = Field(None, description="why the segment failed")
    created_at: datetime
    updated_at: datetime


class Intrinsics(BaseModel):
    segment_id: str
    verdict: str = Field(examples=["ok"])
    camera_source: str = Field(
        "segment", description="'segment' (fitted from this segment), 'pooled' (fitted from "
        "this segment's frame pairs with those of up to four earlier segments of its device), "
        "'device' when the segment turned too little, nothing could be pooled and the same "
        "device's newest calibration is used, or 'known' when the device's camera was given "
        "(PUT /devices/{device_id}/camera)"
    )  # fmt: skip
    fx: float | None = Field(examples=[612.4])
    fy: float | None = Field(examples=[612.4])
    cx: float
    cy: float
    width: int
    height: int
    K: list[list[float]] | None
    r_z_min: float
    frames_used: int
    frames_total: int
    camera_height_m: float | None
    pitch_deg: float | None
    roll_deg: float | None
    yaw_deg: float | None
    focal_interval: list[float] | None = Field(
        None, description="90 % interval of fx (px; a block bootstrap over the segment's time)"
    )
    height_interval_m: list[float] | None = Field(None, description="90 % interval of the height")
    pitch_interval_deg: list[float] | None = None
    roll_interval_deg: list[float] | None = None
    reasons: list[str] = Field(
        [], description="why the verdict is not 'calibrated' (a wide interval, an implausible "
        "mount, too few stretches of road that turned)"
    )  # fmt: skip
    pooled_segments: int = Field(
        1, description="segments of the device whose frame pairs the focal fit pooled (this "
        "one and up to four earlier ones)"
    )  # fmt: skip
    pitch_source: str = Field(
        "road_plane", description="'vanishing_point' (where the road's straight lines meet "
        "in the frames) or 'road_plane' (the plane fitted to the road's flow or depth)"
    )  # fmt: skip


class Feature(BaseModel):
    type: Literal["Feature"] = "Feature"
    id: int | str | None = None
    geometry: dict[str, Any]
    properties: dict[str, Any]


class FeatureCollection(BaseModel):
    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[Feature]
    numberReturned: int | None = None  # noqa: N815 (OGC API Features' name)
    links: list[dict[str, str]] = []


class DataDeleted(BaseModel):
    segments: int = Field(examples=[12], description="segments deleted")
    observations: int = Field(examples=[4210], description="lane observations deleted")
    map_lanes: int = Field(examples=[9], description="map lanes removed with them")
    refusing: int = Field(examples=[2], description="map cells being fused again without them")


class Health(BaseModel):
    status: str = Field(examples=["ok"])
    checks: dict[str, str] = Field(default_factory=dict, examples=[{"database": "ok"}])


class KeyRequest(BaseModel):
    model_config = {"extra": "forbid"}
    name: str = Field(min_length=1, max_length=200, examples=["fleet-7"])
    scopes: list[Literal["upload", "read", "admin"]] = Field(
        ["upload", "read"], min_length=1, description="what the key may do"
    )

    @field_validator("name")
    @classmethod
    def printable(cls, name: str) -> str:
        if problem := unprintable(name):
            raise ValueError(problem)
        return name


class NewKey(BaseModel):
    contributor_id: int
    name: str
    scopes: list[str]
    key: str = Field(description="shown this once; only its hash is kept")


class SegmentList(BaseModel):
    segments: list[SegmentStatus]
    total: int = Field(examples=[37], description="all of the key's segments")


class PairPoint(BaseModel):
    rz: float = Field(description="the pair's turn about the camera's vertical, rad")
    f_hat: float | None = Field(description="the pair's focal length estimate, px (none when "
                                "the pair drove straight)")  # fmt: skip
    used: bool = Field(description="counted in the focal fit (|r_z| >= r_z_min)")


class BandPoint(BaseModel):
    rz: float
    lower: float
    upper: float


class CalibrationPicture(BaseModel):
    """The calibration picture of the Depth3DLane paper, in the video's pixels."""

    segment_id: str
    verdict: str
    camera_source: str
    fx: float | None
    width: int
    fit_width: int = Field(description="the width (px) of the frames the fit ran on")
    r_z_min: float
    r_z_threshold: float = Field(description="the |r_z| a pair needed to be used: r_z_min "
                                 "per 0.1 s between its frames")  # fmt: skip
    rz_span: float = Field(description="the |r_z| range worth plotting, rad")
    frames_used: int
    frames_total: int
    camera_height_m: float | None
    pitch_deg: float | None
    pairs: list[PairPoint]
    band: list[BandPoint] = Field(description="the tolerance band the fit used round the "
                                  "focal length, 2f²/(W²|r_z|) at the fit's size (f, W in "
                                  "fit_width pixels), in the video's pixels, sampled")  # fmt: skip


class SegmentFrameInfo(BaseModel):
    frame_index: int
    t_s: float
    lanes: int = Field(description="lanes drawn on it")
    url: str


class MapExtent(BaseModel):
    bbox: list[float] | None = Field(description="[min lon, min lat, max lon, max lat] of the "
                                     "published lanes; null when there are none")  # fmt: skip
    lanes: int = Field(description="published lanes")
    candidates: int = Field(
        0,
        description="lanes fusion has made that wait for publication (GET /map/lanes?"
        "include=candidates shows a key its own)",
    )
    publish_min_traversals: int = Field(3, description="traversals a lane needs to be published")
    publish_min_devices: int = Field(2, description="devices among them")
