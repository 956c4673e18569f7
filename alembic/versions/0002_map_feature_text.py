"""Each map lane keeps its GeoJSON Feature text, written by the database whenever the row is
written (a trigger on both back ends), so that a box query returns stored text instead of
building it per row (measured in benchmarks/map_query.py: the building was about half of the
query's time).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-14
"""

import sqlalchemy as sa

from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None

#: The Feature of row ``r`` (RFC 7946), in each dialect's string functions; the same text.
FEATURE = {
    "postgresql": (
        '\'{"type":"Feature","id":\' || r.id || \',"geometry":{"type":"LineString",'
        '"coordinates":\' || r.coordinates || \'},"properties":{"id":\' || r.id || '
        "',\"category\":' || r.category || ',\"n_observations\":' || r.n_observations || "
        "',\"n_contributors\":' || r.n_contributors || ',\"confidence\":' || "
        'round(r.confidence::numeric, 4) || \',"updated_at":"\' || '
        "to_char(r.updated_at AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS\"Z\"') || '\"}}'"
    ),
    "sqlite": (
        '\'{"type":"Feature","id":\' || r.id || \',"geometry":{"type":"LineString",'
        '"coordinates":\' || r.coordinates || \'},"properties":{"id":\' || r.id || '
        "',\"category\":' || r.category || ',\"n_observations\":' || r.n_observations || "
        "',\"n_contributors\":' || r.n_contributors || ',\"confidence\":' || "
        'round(r.confidence, 4) || \',"updated_at":"\' || '
        "strftime('%Y-%m-%dT%H:%M:%SZ', r.updated_at) || '\"}}'"
    ),
}
WRITTEN = "category, n_observations, n_contributors, confidence, updated_at, coordinates"


def upgrade() -> None:
    op.add_column("map_lanes", sa.Column("feature", sa.Text))
    if op.get_bind().dialect.name == "postgresql":
        op.execute(
            f"""CREATE OR REPLACE FUNCTION map_lanes_set_geom() RETURNS trigger AS $$
            BEGIN
              NEW.geom := ST_SetSRID(ST_GeomFromGeoJSON(
                '{{"type":"LineString","coordinates":' || NEW.coordinates || '}}'), 4326);
              NEW.feature := {FEATURE["postgresql"].replace("r.", "NEW.")};
              RETURN NEW;
            END $$ LANGUAGE plpgsql"""
        )
        op.execute("DROP TRIGGER map_lanes_geom ON map_lanes")
        op.execute(
            f"CREATE TRIGGER map_lanes_geom BEFORE INSERT OR UPDATE OF {WRITTEN} ON map_lanes "
            "FOR EACH ROW EXECUTE FUNCTION map_lanes_set_geom()"
        )
        op.execute("UPDATE map_lanes SET coordinates = coordinates")  # fires the trigger
        return
    expr = FEATURE["sqlite"].replace("r.", "new.")
    op.execute(
        "CREATE TRIGGER map_lanes_feature_insert AFTER INSERT ON map_lanes BEGIN "
        f"UPDATE map_lanes SET feature = {expr} WHERE id = new.id; END"
    )
    op.execute(
        f"CREATE TRIGGER map_lanes_feature_update AFTER UPDATE OF {WRITTEN} ON map_lanes "
        f"BEGIN UPDATE map_lanes SET feature = {expr} WHERE id = new.id; END"
    )
    op.execute(f"UPDATE map_lanes SET feature = {FEATURE['sqlite'].replace('r.', '')}")


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP TRIGGER map_lanes_geom ON map_lanes")
        op.execute(
            """CREATE OR REPLACE FUNCTION map_lanes_set_geom() RETURNS trigger AS $$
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
    else:
        op.execute("DROP TRIGGER map_lanes_feature_insert")
        op.execute("DROP TRIGGER map_lanes_feature_update")
    with op.batch_alter_table("map_lanes") as batch:
        batch.drop_column("feature")
