"""The database tables (SQLAlchemy 2.0 ORM). Geometry is kept portable: each line is GeoJSON
coordinate text plus its bounding box; the spatial index is the back end's own (an R*Tree
table on SQLite, a PostGIS geometry with a GiST index on PostgreSQL), kept in step by
triggers that the migration creates, so the ORM writes the same rows on both."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column


def utcnow() -> datetime:
    return datetime.now(UTC)


class UtcDateTime(TypeDecorator):
    """A time stored in UTC and read back aware, on both back ends (SQLite keeps no time
    zone, so its times would come back naive and not compare with aware ones)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"a time without a time zone cannot be stored: {value}")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class Base(DeclarativeBase):
    pass


class Contributor(Base):
    """Someone who uploads, identified by an API key stored as its SHA-256 only."""

    __tablename__ = "contributors"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    key_prefix: Mapped[str] = mapped_column(String(16), unique=True)
    key_sha256: Mapped[str] = mapped_column(String(64))
    #: What the key may do: ``upload``, ``read``, ``admin`` (``api_keys.SCOPES``), comma-separated.
    scopes: Mapped[str] = mapped_column(String(64), default="upload,read")
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(UtcDateTime())


class Segment(Base):
    __tablename__ = "segments"
    __table_args__ = (
        UniqueConstraint("contributor_id", "content_sha256", name="uq_segment_content"),
        UniqueConstraint("contributor_id", "idempotency_key", name="uq_segment_idempotency"),
        Index("ix_segments_status_updated", "status", "updated_at"),
    )
    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    contributor_id: Mapped[int] = mapped_column(ForeignKey("contributors.id"))
    device_id: Mapped[str | None] = mapped_column(String(200))
    recorded_at: Mapped[datetime | None] = mapped_column(UtcDateTime())
    idempotency_key: Mapped[str | None] = mapped_column(String(200))
    content_sha256: Mapped[str] = mapped_column(String(64))
    video_key: Mapped[str] = mapped_column(String(100))
    video_bytes: Mapped[int] = mapped_column(BigInteger)
    gps_key: Mapped[str] = mapped_column(String(100))
    frames: Mapped[int] = mapped_column(Integer)
    fps: Mapped[float] = mapped_column(Float)
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(32))
    stage_done: Mapped[int] = mapped_column(Integer, default=0)
    stage_total: Mapped[int] = mapped_column(Integer, default=0)
    error: Mapped[str | None] = mapped_column(Text)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    pipeline_version: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    #: Where the vehicle drove, GeoJSON coordinates (set with the observations).
    path: Mapped[str | None] = mapped_column(Text)
    #: The box its lane observations cover (set with them).
    min_lon: Mapped[float | None] = mapped_column(Float)
    min_lat: Mapped[float | None] = mapped_column(Float)
    max_lon: Mapped[float | None] = mapped_column(Float)
    max_lat: Mapped[float | None] = mapped_column(Float)


class Calibration(Base):
    """The fitted camera of a segment (``calibration.SegmentCalibration.to_json()``)."""

    __tablename__ = "calibrations"
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), primary_key=True)
    pipeline_version: Mapped[str] = mapped_column(String(16))
    verdict: Mapped[str] = mapped_column(String(32))
    result: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)


class SegmentFrame(Base):
    """A frame of a segment with its detected lanes drawn on it (a JPEG in the blob store),
    for the contributor to see what the detector saw; shown to them and to operators only."""

    __tablename__ = "segment_frames"
    __table_args__ = (UniqueConstraint("segment_id", "frame_index", name="uq_segment_frame"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), index=True)
    frame_index: Mapped[int] = mapped_column(Integer)
    t_s: Mapped[float] = mapped_column(Float)
    lanes: Mapped[int] = mapped_column(Integer)  # lanes drawn
    blob_key: Mapped[str] = mapped_column(String(100))


class LaneObservation(Base):
    """One lane seen in one frame of one segment, in WGS84 with ellipsoidal height."""

    __tablename__ = "lane_observations"
    __table_args__ = (
        UniqueConstraint(
            "segment_id", "pipeline_version", "frame_index", "lane_index", name="uq_observation"
        ),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), index=True)
    pipeline_version: Mapped[str] = mapped_column(String(16))
    frame_index: Mapped[int] = mapped_column(Integer)
    lane_index: Mapped[int] = mapped_column(Integer)
    contributor_id: Mapped[int] = mapped_column(ForeignKey("contributors.id"))
    device_id: Mapped[str | None] = mapped_column(String(200))
    observed_at: Mapped[datetime | None] = mapped_column(UtcDateTime())
    t_s: Mapped[float] = mapped_column(Float)  # seconds from the segment's first frame
    category: Mapped[int] = mapped_column(Integer)
    confidence: Mapped[float] = mapped_column(Float)
    coordinates: Mapped[str] = mapped_column(Text)  # GeoJSON [[lon, lat, h], ...]
    min_lon: Mapped[float] = mapped_column(Float)
    min_lat: Mapped[float] = mapped_column(Float)
    max_lon: Mapped[float] = mapped_column(Float)
    max_lat: Mapped[float] = mapped_column(Float)


class MapLane(Base):
    """A lane of the map, fused from the segments in ``map_lane_sources``; readers see it once
    it is ``published`` (seen by enough traversals and devices), a candidate until then."""

    __tablename__ = "map_lanes"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    category: Mapped[int] = mapped_column(Integer, index=True)
    n_observations: Mapped[int] = mapped_column(Integer)  # traversals that saw it
    n_detections: Mapped[int] = mapped_column(Integer, default=1)  # frames, all traversals
    n_contributors: Mapped[int] = mapped_column(Integer)
    n_devices: Mapped[int] = mapped_column(Integer, default=1)
    sigma_m: Mapped[float | None] = mapped_column(Float)
    confidence: Mapped[float] = mapped_column(Float)
    first_seen: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    last_seen: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    published: Mapped[bool] = mapped_column(Boolean, default=False, index=True)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    coordinates: Mapped[str] = mapped_column(Text)
    min_lon: Mapped[float] = mapped_column(Float)
    min_lat: Mapped[float] = mapped_column(Float)
    max_lon: Mapped[float] = mapped_column(Float)
    max_lat: Mapped[float] = mapped_column(Float)
    #: The whole GeoJSON Feature, written by the database's trigger (never by the ORM).
    feature: Mapped[str | None] = mapped_column(Text, insert_default=None)
    #: The map cell that owns it (``fusion.cells.Cell.key``): fused with that cell, in one
    #: transaction.
    cell: Mapped[str | None] = mapped_column(String(32), index=True)


class MapLaneSource(Base):
    """A segment whose observations went into a map lane."""

    __tablename__ = "map_lane_sources"
    map_lane_id: Mapped[int] = mapped_column(
        ForeignKey("map_lanes.id", ondelete="CASCADE"), primary_key=True
    )
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), primary_key=True, index=True)


class TraversalLineRow(Base):
    """One line as one segment saw it (``fusion_model.TraversalLine``), in WGS84: computed once
    per segment and pipeline version, reused whenever its cells are fused again."""

    __tablename__ = "traversal_lines"
    __table_args__ = (
        UniqueConstraint("segment_id", "pipeline_version", "line_index", name="uq_traversal_line"),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), index=True)
    pipeline_version: Mapped[str] = mapped_column(String(16))
    line_index: Mapped[int] = mapped_column(Integer)
    category: Mapped[int] = mapped_column(Integer)
    confidence: Mapped[float] = mapped_column(Float)
    n_detections: Mapped[int] = mapped_column(Integer)
    coordinates: Mapped[str] = mapped_column(Text)  # GeoJSON [[lon, lat, h], ...]
    support: Mapped[str] = mapped_column(Text)  # JSON list, one weight per point


class SegmentCell(Base):
    """A map cell a segment's stored lines come near (``fusion.cells.cells_near``), written
    and deleted with them: the segment is fused in that cell."""

    __tablename__ = "segment_cells"
    segment_id: Mapped[str] = mapped_column(ForeignKey("segments.id"), primary_key=True)
    cell: Mapped[str] = mapped_column(String(32), primary_key=True, index=True)


class BlobHold(Base):
    """A blob that an upload (or a stage writing drawn frames) has stored and not yet handed
    to a row: content-addressed blobs are shared, so a refused upload must not delete bytes
    that another upload in flight holds (``segments.blob_refs``)."""

    __tablename__ = "blob_holds"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    holder: Mapped[str] = mapped_column(String(64), index=True)
    blob_key: Mapped[str] = mapped_column(String(100), index=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)


class DeviceCamera(Base):
    """A camera a contributor knows for one of their devices (a chessboard calibration, a
    data sheet), in the calibration's own JSON form (``geometry.camera_file.camera_json``):
    their segments of that ``device_id`` use it instead of fitting one."""

    __tablename__ = "device_cameras"
    __table_args__ = (UniqueConstraint("contributor_id", "device_id", name="uq_device_camera"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    contributor_id: Mapped[int] = mapped_column(ForeignKey("contributors.id"))
    device_id: Mapped[str] = mapped_column(String(200))
    camera: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
