"""Databases of their own for tests, made beside the one ``LANEMAP_TEST_DATABASE_URL`` names
and dropped after."""

from __future__ import annotations

import uuid

from sqlalchemy import text

from mapping_service.core.database import make_engine


def _admin_execute(admin_url: str, sql: str) -> None:
    engine = make_engine(admin_url)
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as c:
        c.execute(text(sql))
    engine.dispose()


def fresh_database(admin_url: str, prefix: str = "lanemap_test") -> str:
    """The URL of a new, empty database on the server of ``admin_url``."""
    name = f"{prefix}_{uuid.uuid4().hex[:8]}"
    _admin_execute(admin_url, f"CREATE DATABASE {name}")
    return f"{admin_url.rpartition('/')[0]}/{name}"


def drop_database(admin_url: str, url: str) -> None:
    _admin_execute(admin_url, f"DROP DATABASE IF EXISTS {url.rpartition('/')[2]} WITH (FORCE)")
