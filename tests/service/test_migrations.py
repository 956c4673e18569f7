"""The migrations on each back end: up, down to nothing and up again; and the stored Feature
text, written by the database's triggers, follows every write of a map lane."""

from __future__ import annotations

import json
import os

from sqlalchemy import inspect, text

from alembic import command
from mapping_service.database import make_engine
from mapping_service.migrations import alembic_config, upgrade
from tests.service.postgres import drop_database, fresh_database


def test_up_down_and_up_again_and_the_feature_follows_each_write(tmp_path):
    admin = os.environ.get("LANEMAP_TEST_DATABASE_URL")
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
