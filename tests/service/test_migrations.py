"""The migrations on each back end: up, down to nothing and up again; and the stored Feature
text, written by the database's triggers, follows every write of a map lane."""

from __future__ import annotations

import json

from sqlalchemy import inspect, text

from alembic import command
from mapping_service.core.database import make_engine
from mapping_service.core.migrations import alembic_config, upgrade
from tests.backends import env_or_fallback
from tests.service.postgres import drop_database, fresh_database


def test_up_down_and_up_again_and_the_feature_follows_each_write(tmp_path):
    admin = env_or_fallback("LANEMAP_TEST_DATABASE_URL", "")
    url = fresh_database(admin) if admin else f"sqlite:///{tmp_path / 'm.sqlite'}"
    upgrade(url)
    command.downgrade(alembic_config(url), "base")
    engine = make_engine(url)
    assert "map_lanes" not in inspect(engine).get_table_names()
    upgrade(url)
    coords = [[5.0, 52.0, 1.5], [5.0001, 52.0, 1.5]]
    with engine.begin() as c:
        c.execute(
            text(
                "INSERT INTO map_lanes (category, n_observations, n_contributors, confidence, "
                "updated_at, coordinates, min_lon, min_lat, max_lon, max_lat) VALUES "
                "(3, 1, 1, 0.81234, '2026-12-01 10:00:00+00:00', :c, 5.0, 52.0, 5.0001, 52.0)"
            ),
            {"c": json.dumps(coords)},
        )
        c.execute(text("UPDATE map_lanes SET n_observations = 4, n_contributors = 2"))
        feature = json.loads(c.execute(text("SELECT feature FROM map_lanes")).scalar_one())
    engine.dispose()
    if admin:
        drop_database(admin, url)
    assert feature["type"] == "Feature" and feature["geometry"]["coordinates"] == coords
    props = feature["properties"]
    assert props["n_observations"] == 4 and props["n_contributors"] == 2 and props["category"] == 3
    assert props["confidence"] == 0.8123 and props["updated_at"] == "2026-12-01T10:00:00Z"


def test_the_fused_map_migration_runs_on_a_database_with_data(tmp_path):
    """0002 -> 0003 with rows in place: the one-to-one lanes go, segments and the Feature
    text carry on (SQLite adds no column with a non-constant default to a full table); then
    0008 sends the mapped segments back to fusion, cell by cell."""
    admin = env_or_fallback("LANEMAP_TEST_DATABASE_URL", "")
    url = fresh_database(admin) if admin else f"sqlite:///{tmp_path / 'm.sqlite'}"
    command.upgrade(alembic_config(url), "0002")
    engine = make_engine(url)
    coords = json.dumps([[5.0, 52.0, 1.5], [5.0001, 52.0, 1.5]])
    with engine.begin() as c:
        c.execute(text("INSERT INTO contributors (id, name, key_prefix, key_sha256, created_at) "
                       "VALUES (1, 'a', 'p', 's', '2026-12-01 10:00:00+00:00')"))  # fmt: skip
        c.execute(text(
            "INSERT INTO segments (id, contributor_id, content_sha256, video_key, video_bytes, "
            "gps_key, frames, fps, width, height, status, stage_done, stage_total, attempts, "
            "pipeline_version, created_at, updated_at) VALUES ('s1', 1, 'h', 'v', 1, 'g', 10, "
            "10.0, 480, 320, 'mapped', 10, 10, 1, '1', '2026-12-01 10:00:00+00:00', "
            "'2026-12-01 10:00:00+00:00')"
        ))  # fmt: skip
        c.execute(text(
            "INSERT INTO lane_observations (id, segment_id, pipeline_version, frame_index, "
            "lane_index, contributor_id, t_s, category, confidence, coordinates, min_lon, "
            "min_lat, max_lon, max_lat) VALUES (1, 's1', '1', 0, 0, 1, 0.0, 1, 0.5, :c, 5.0, "
            "52.0, 5.0001, 52.0)"
        ), {"c": coords})  # fmt: skip
        for k, source in ((1, 1), (2, None)):
            c.execute(text(
                "INSERT INTO map_lanes (id, category, n_observations, n_contributors, confidence,"
                " updated_at, source_observation_id, coordinates, min_lon, min_lat, max_lon, "
                "max_lat) VALUES (:k, 3, 1, 1, 0.5, '2026-12-01 10:00:00+00:00', :s, :c, 5.0, "
                "52.0, 5.0001, 52.0)"
            ), {"k": k, "s": source, "c": coords})  # fmt: skip
    command.upgrade(alembic_config(url), "0007")
    with engine.connect() as c:
        lanes = c.execute(text("SELECT id, first_seen, published, feature FROM map_lanes")).all()
        segment = c.execute(text("SELECT status, path FROM segments")).one()
    # 0008: lanes fused by whole areas belong to no cell: they go, and their segments wait
    # for fusion again, with every frame done (the reconciler sends those to fusion).
    upgrade(url)
    with engine.connect() as c:
        left = c.execute(text("SELECT count(*) FROM map_lanes")).scalar_one()
        after = c.execute(text("SELECT status, stage_done, stage_total FROM segments")).one()
    engine.dispose()
    if admin:
        drop_database(admin, url)
    assert [r[0] for r in lanes] == [2] and not lanes[0][2]
    assert lanes[0][1] is not None
    assert json.loads(lanes[0][3])["properties"]["first_seen"] == "2026-12-01T10:00:00Z"
    assert tuple(segment) == ("mapped", None)
    assert left == 0 and tuple(after) == ("detecting", 10, 10)
