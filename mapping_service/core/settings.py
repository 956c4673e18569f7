"""The service's settings: environment variables with the prefix ``LANEMAP_`` (or a ``.env``
file), with defaults that make ``lanemap serve`` run embedded under ``./lanemap-data``."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

#: Bumped when a change to the workers changes their results: a segment's results are kept
#: per pipeline version, and a rerun of the same version replaces, never adds.
PIPELINE_VERSION = "1"


class PrivacyZone(BaseModel):
    """A circle inside which nothing from a trace is published (``privacy_zones``)."""

    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    radius_m: float = Field(gt=0, le=50_000)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="LANEMAP_", env_file=".env", extra="ignore")

    data_dir: Path = Field(Path("lanemap-data"), description="blobs, SQLite files, logs")
    database_url: str | None = Field(None, description="default: SQLite in data_dir")
    broker_url: str | None = Field(None, description="default: a SQLite file in data_dir")
    max_video_bytes: int = 2 * 1024**3
    max_gps_bytes: int = 16 * 1024**2
    #: Limits on an uploaded video, checked from its headers before any frame is decoded.
    max_video_s: float = 3600.0
    max_video_pixels: int = 4096 * 2304
    max_video_frames: int = 216_000
    #: The worker decodes each video in a child process with this much address space and time.
    decode_memory_bytes: int = 8 * 1024**3
    decode_timeout_s: float = 1800.0
    #: Whether GET /map/lanes needs an API key.
    map_requires_key: bool = False
    #: The largest area of one /map/lanes box, square degrees (OpenStreetMap's limit).
    max_bbox_area_deg2: float = 0.25
    max_page_size: int = 1000
    #: Frames per second of video the lane worker detects on.
    lane_fps: float = 2.0
    #: Whether each lane is followed through a segment's frames and smoothed along the road
    #: before it is stored (``fusion.lane_tracking``); off stores each frame's detections.
    lane_tracking: bool = True
    depth_checkpoint: Path | None = None
    lanes_checkpoint: Path | None = None
    #: ``module:callable`` building the lane detector; the trained network when unset (tests
    #: that must not depend on it name a fake behind ``model.inference.LaneDetector``).
    lane_detector_factory: str | None = None
    r_z_min: float = 0.03
    task_max_retries: int = 3
    #: Stage starts (retries and redeliveries included) after which a segment is failed.
    max_attempts: int = 10
    #: A segment whose status has not moved for this long in a non-final state is re-enqueued.
    stuck_after_s: float = 900.0
    #: A fused lane is published once this many traversals from this many devices saw it;
    #: until then it is a candidate that readers do not see.
    publish_min_traversals: int = 3
    publish_min_devices: int = 2
    #: Circles inside which no published lane has a point (JSON list of lat, lon, radius_m).
    privacy_zones: list[PrivacyZone] = []

    #: ``json`` (one object a line, with the segment id while one is processed) or ``text``.
    log_format: str = "json"
    #: Requests a minute one API key may make (0: no limit).
    key_requests_per_minute: int = 600
    #: Bytes one API key may upload per UTC day, every byte received counted (0: no limit).
    key_daily_upload_bytes: int = 50 * 1024**3
    #: The most bytes a second one API process reads of all uploads together (0: no cap):
    #: bulk ingest then leaves the CPU to the map's readers.
    upload_bytes_per_s: int = 0
    #: Where request and byte counts are kept so that every API process sees them: a Redis
    #: URL; default the broker when it is Redis, else the API process's memory (embedded).
    limits_url: str | None = None
    #: Where blobs live: ``local`` (files under data_dir, one machine) or ``s3`` (a bucket of
    #: an S3-compatible store, e.g. MinIO; blobs are then cached under data_dir/blob-cache).
    blob_store: Literal["local", "s3"] = "local"
    #: The S3 endpoint (MinIO: ``http://minio:9000``); AWS's own when unset.
    s3_endpoint_url: str | None = None
    s3_bucket: str = "lanemap"
    s3_region: str = "us-east-1"
    #: The store's credentials; boto3's usual sources (environment, profile) when unset.
    s3_access_key_id: str | None = None
    s3_secret_access_key: str | None = None

    @property
    def resolved_limits_url(self) -> str:
        if self.limits_url:
            return self.limits_url
        broker = self.resolved_broker_url
        return broker if broker.startswith(("redis://", "rediss://")) else "memory://"

    @property
    def resolved_database_url(self) -> str:
        return self.database_url or f"sqlite:///{(self.data_dir / 'lanemap.sqlite').resolve()}"

    @property
    def resolved_broker_url(self) -> str:
        return self.broker_url or f"sqla+sqlite:///{(self.data_dir / 'broker.sqlite').resolve()}"

    @property
    def blob_dir(self) -> Path:
        return self.data_dir / "blobs"


@lru_cache
def get_settings() -> Settings:
    return Settings()
