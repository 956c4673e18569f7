"""The first schema: contributors, segments, calibrations, lane observations, map lanes, and
the map's spatial index (an R*Tree on SQLite, PostGIS geometry with GiST on PostgreSQL).

Revision ID: 0001
Revises:
Create Date: 2026-12-14
"""

import sqlalchemy as sa

from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

TS = sa.DateTime(timezone=True)


def _bbox_columns() -> list[sa.Column]:
    return [
        sa.Column(n, sa.Float, nullable=False) for n in ("min_lon", "min_lat", "max_lon", "max_lat")
    ]


def upgrade() -> None:
    op.create_table(
        "contributors",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("key_prefix", sa.String(16), nullable=False, unique=True),
        sa.Column("key_sha256", sa.String(64), nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("revoked_at", TS),
    )
    op.create_table(
        "segments",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("contributor_id", sa.Integer, sa.ForeignKey("contributors.id"), nullable=False),
        sa.Column("device_id", sa.String(200)),
        sa.Column("recorded_at", TS),
        sa.Column("idempotency_key", sa.String(200)),
        sa.Column("content_sha256", sa.String(64), nullable=False),
        sa.Column("video_key", sa.String(100), nullable=False),
        sa.Column("video_bytes", sa.BigInteger, nullable=False),
        sa.Column("gps_key", sa.String(100), nullable=False),
        sa.Column("frames", sa.Integer, nullable=False),
        sa.Column("fps", sa.Float, nullable=False),
        sa.Column("width", sa.Integer, nullable=False),
        sa.Column("height", sa.Integer, nullable=False),
        sa.Column("status", sa.String(32), nullable=False),
        sa.Column("stage_done", sa.Integer, nullable=False),
        sa.Column("stage_total", sa.Integer, nullable=False),
        sa.Column("error", sa.Text),
        sa.Column("attempts", sa.Integer, nullable=False),
        sa.Column("pipeline_version", sa.String(16), nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("updated_at", TS, nullable=False),
        sa.UniqueConstraint("contributor_id", "content_sha256", name="uq_segment_content"),
        sa.UniqueConstraint("contributor_id", "idempotency_key", name="uq_segment_idempotency"),
    )
    op.create_index("ix_segments_status_updated", "segments", ["status", "updated_at"])
    op.create_table(
        "calibrations",
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), primary_key=True),
        sa.Column("pipeline_version", sa.String(16), nullable=False),
        sa.Column("verdict", sa.String(32), nullable=False),
        sa.Column("result", sa.JSON, nullable=False),
        sa.Column("created_at", TS, nullable=False),
    )
    op.create_table(
        "lane_observations",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), nullable=False),
        sa.Column("pipeline_version", sa.String(16), nullable=False),
        sa.Column("frame_index", sa.Integer, nullable=False),
        sa.Column("lane_index", sa.Integer, nullable=False),
        sa.Column("contributor_id", sa.Integer, sa.ForeignKey("contributors.id"), nullable=False),
        sa.Column("device_id", sa.String(200)),
        sa.Column("observed_at", TS),
        sa.Column("t_s", sa.Float, nullable=False),
        sa.Column("category", sa.Integer, nullable=False),
        sa.Column("confidence", sa.Float, nullable=False),
        sa.Column("coordinates", sa.Text, nullable=False),
        *_bbox_columns(),
        sa.UniqueConstraint(
            "segment_id", "pipeline_version", "frame_index", "lane_index", name="uq_observation"
        ),
    )
    op.create_index("ix_lane_observations_segment_id", "lane_observations", ["segment_id"])
    op.create_table(
        "map_lanes",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("category", sa.Integer, nullable=False),
        sa.Column("n_observations", sa.Integer, nullable=False),
        sa.Column("n_contributors", sa.Integer, nullable=False),
        sa.Column("confidence", sa.Float, nullable=False),
        sa.Column("updated_at", TS, nullable=False),
        sa.Column(
            "source_observation_id",
            sa.Integer,
            sa.ForeignKey("lane_observations.id", ondelete="CASCADE"),
            unique=True,
        ),
        sa.Column("coordinates", sa.Text, nullable=False),
        *_bbox_columns(),
    )
    op.create_index("ix_map_lanes_category", "map_lanes", ["category"])
    if op.get_bind().dialect.name == "postgresql":
        _postgis_index()
    else:
        _sqlite_rtree()


def _postgis_index() -> None:
    op.execute("CREATE EXTENSION IF NOT EXISTS postgis")
    op.execute("ALTER TABLE map_lanes ADD COLUMN geom geometry(LineStringZ, 4326)")
    op.execute(
        """CREATE FUNCTION map_lanes_set_geom() RETURNS trigger AS $$
        BEGIN
          NEW.geom := ST_SetSRID(ST_GeomFromGeoJSON(
            '{"type":"LineString","coordinates":' || NEW.coordinates || '}'), 4326);
          RETURN NEW;
        END $$ LANGUAGE plpgsql"""
    )
    op.execute(
        "CREATE TRIGGER map_lanes_geom BEFORE INSERT OR UPDATE OF coordinates ON map_lanes "
        "FOR EACH ROW EXECUTE FUNCTION map_lanes_set_geom()"
    )
    op.execute("CREATE INDEX ix_map_lanes_geom ON map_lanes USING gist (geom)")


def _sqlite_rtree() -> None:
    # R*Tree boxes are 32-bit floats rounded outwards, so they only ever widen a lane's box.
    op.execute(
        "CREATE VIRTUAL TABLE map_lanes_rtree USING rtree(id, min_lon, max_lon, min_lat, max_lat)"
    )
    op.execute(
        "CREATE TRIGGER map_lanes_rtree_insert AFTER INSERT ON map_lanes BEGIN "
        "INSERT INTO map_lanes_rtree VALUES "
        "(new.id, new.min_lon, new.max_lon, new.min_lat, new.max_lat); END"
    )
    op.execute(
        "CREATE TRIGGER map_lanes_rtree_update AFTER UPDATE OF min_lon, min_lat, max_lon, "
        "max_lat ON map_lanes BEGIN UPDATE map_lanes_rtree SET min_lon = new.min_lon, "
        "max_lon = new.max_lon, min_lat = new.min_lat, max_lat = new.max_lat "
        "WHERE id = new.id; END"
    )
    op.execute(
        "CREATE TRIGGER map_lanes_rtree_delete AFTER DELETE ON map_lanes BEGIN "
        "DELETE FROM map_lanes_rtree WHERE id = old.id; END"
    )


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP TRIGGER IF EXISTS map_lanes_geom ON map_lanes")
        op.execute("DROP FUNCTION IF EXISTS map_lanes_set_geom()")
    else:
        op.execute("DROP TABLE IF EXISTS map_lanes_rtree")
    for table in ("map_lanes", "lane_observations", "calibrations", "segments", "contributors"):
        op.drop_table(table)
