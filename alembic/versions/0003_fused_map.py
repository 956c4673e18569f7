"""The fused map: each map lane keeps what fusion knows of it (devices, detections, lateral
spread, first and last seen, whether it is published yet) and which segments it came from;
each segment keeps where it drove and the box its observations cover, so that fusion finds
the segments that overlap a new one; and each segment's own lines (what fusion finds from
that segment alone), kept so that fusing an area again does not redo them. The Feature text
(migration 0002) carries the new properties.

``map_lanes.source_observation_id`` (the one-to-one publishing this replaces) stays, always
null: dropping a column with a foreign key rebuilds the table on SQLite, and its triggers
and R*Tree with it.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15
"""

import sqlalchemy as sa

from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

#: Each property of a lane's Feature as each dialect writes it from row ``r``.
NUMBERS = ("category", "n_observations", "n_detections", "n_contributors", "n_devices")
TIME = {
    "postgresql": "to_char({} AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS\"Z\"')",
    "sqlite": "strftime('%Y-%m-%dT%H:%M:%SZ', {})",
}
ROUND = {"postgresql": "round({}::numeric, {})", "sqlite": "round({}, {})"}
WRITTEN = (
    "category, n_observations, n_detections, n_contributors, n_devices, sigma_m, confidence, "
    "first_seen, last_seen, updated_at, coordinates"
)


def feature(dialect: str, r: str) -> str:
    """The SQL text expression of the Feature of row ``r``."""
    parts = [f"',\"{n}\":' || {r}.{n}" for n in NUMBERS]
    sigma = ROUND[dialect].format(f"{r}.sigma_m", 3)
    parts.append(f"',\"sigma_m\":' || COALESCE({sigma} || '', 'null')")
    parts.append(f"',\"confidence\":' || {ROUND[dialect].format(f'{r}.confidence', 4)}")
    for name in ("first_seen", "last_seen", "updated_at"):
        when = TIME[dialect].format(f"{r}.{name}")
        parts.append(f"',\"{name}\":' || COALESCE('\"' || {when} || '\"', 'null')")
    return (
        f'\'{{"type":"Feature","id":\' || {r}.id || \',"geometry":{{"type":"LineString",'
        f'"coordinates":\' || {r}.coordinates || \'}},"properties":{{"id":\' || {r}.id || '
        + " || ".join(parts)
        + " || '}}'"
    )


def upgrade() -> None:
    with op.batch_alter_table("segments") as batch:
        for name in ("min_lon", "min_lat", "max_lon", "max_lat"):
            batch.add_column(sa.Column(name, sa.Float))
        batch.add_column(sa.Column("path", sa.Text))
    op.add_column("map_lanes", sa.Column("n_detections", sa.Integer, server_default="1"))
    op.add_column("map_lanes", sa.Column("n_devices", sa.Integer, server_default="1"))
    op.add_column("map_lanes", sa.Column("sigma_m", sa.Float))
    # No CURRENT_TIMESTAMP default: SQLite adds no column with a non-constant default to a
    # table with rows. Existing lanes were first and last seen when they were last written.
    op.add_column("map_lanes", sa.Column("first_seen", sa.DateTime(True)))
    op.add_column("map_lanes", sa.Column("last_seen", sa.DateTime(True)))
    op.execute("UPDATE map_lanes SET first_seen = updated_at, last_seen = updated_at")
    op.add_column(
        "map_lanes", sa.Column("published", sa.Boolean, nullable=False, server_default=sa.false())
    )
    op.create_index("ix_map_lanes_published", "map_lanes", ["published"])
    op.create_table(
        "map_lane_sources",
        sa.Column(
            "map_lane_id",
            sa.Integer,
            sa.ForeignKey("map_lanes.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), primary_key=True),
    )
    op.create_index("ix_map_lane_sources_segment_id", "map_lane_sources", ["segment_id"])
    op.create_table(
        "traversal_lines",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("segment_id", sa.String(32), sa.ForeignKey("segments.id"), nullable=False),
        sa.Column("pipeline_version", sa.String(16), nullable=False),
        sa.Column("line_index", sa.Integer, nullable=False),
        sa.Column("category", sa.Integer, nullable=False),
        sa.Column("confidence", sa.Float, nullable=False),
        sa.Column("n_detections", sa.Integer, nullable=False),
        sa.Column("coordinates", sa.Text, nullable=False),
        sa.Column("support", sa.Text, nullable=False),
        sa.UniqueConstraint(
            "segment_id", "pipeline_version", "line_index", name="uq_traversal_line"
        ),
    )
    op.create_index("ix_traversal_lines_segment_id", "traversal_lines", ["segment_id"])
    # The one-to-one lanes (an observation each) would never pass the publication gate and
    # have no sources to be replaced by: they go. Segments mapped before this migration have
    # no driven path, so they take part in fusion once their lane stage has run again.
    op.execute("DELETE FROM map_lanes WHERE source_observation_id IS NOT NULL")
    _feature_triggers(feature, WRITTEN)


def _feature_triggers(expr, written: str) -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute(
            f"""CREATE OR REPLACE FUNCTION map_lanes_set_geom() RETURNS trigger AS $$
            BEGIN
              NEW.geom := ST_SetSRID(ST_GeomFromGeoJSON(
                '{{"type":"LineString","coordinates":' || NEW.coordinates || '}}'), 4326);
              NEW.feature := {expr("postgresql", "NEW")};
              RETURN NEW;
            END $$ LANGUAGE plpgsql"""
        )
        op.execute("DROP TRIGGER map_lanes_geom ON map_lanes")
        op.execute(
            f"CREATE TRIGGER map_lanes_geom BEFORE INSERT OR UPDATE OF {written} ON map_lanes "
            "FOR EACH ROW EXECUTE FUNCTION map_lanes_set_geom()"
        )
        op.execute("UPDATE map_lanes SET coordinates = coordinates")
        return
    op.execute("DROP TRIGGER map_lanes_feature_insert")
    op.execute("DROP TRIGGER map_lanes_feature_update")
    op.execute(
        "CREATE TRIGGER map_lanes_feature_insert AFTER INSERT ON map_lanes BEGIN "
        f"UPDATE map_lanes SET feature = {expr('sqlite', 'new')} WHERE id = new.id; END"
    )
    op.execute(
        f"CREATE TRIGGER map_lanes_feature_update AFTER UPDATE OF {written} ON map_lanes BEGIN "
        f"UPDATE map_lanes SET feature = {expr('sqlite', 'new')} WHERE id = new.id; END"
    )
    op.execute(f"UPDATE map_lanes SET feature = {expr('sqlite', 'map_lanes')}")


def _previous():
    """Migration 0002's Feature expressions and trigger columns, to restore on downgrade."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).with_name("0002_map_feature_text.py")
    spec = importlib.util.spec_from_file_location("lanemap_migration_0002", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.FEATURE, module.WRITTEN


def downgrade() -> None:
    old, written = _previous()
    # The old triggers first: SQLite drops no column a trigger names.
    _feature_triggers(lambda d, r: old[d].replace("r.", f"{r}."), written)
    op.drop_index("ix_traversal_lines_segment_id", "traversal_lines")
    op.drop_table("traversal_lines")
    op.drop_index("ix_map_lane_sources_segment_id", "map_lane_sources")
    op.drop_table("map_lane_sources")
    op.drop_index("ix_map_lanes_published", "map_lanes")
    dropped = {
        "map_lanes": (
            "published",
            "last_seen",
            "first_seen",
            "sigma_m",
            "n_devices",
            "n_detections",
        ),
        "segments": ("path", "max_lat", "max_lon", "min_lat", "min_lon"),
    }
    for table, names in dropped.items():
        for name in names:
            op.execute(f"ALTER TABLE {table} DROP COLUMN {name}")
