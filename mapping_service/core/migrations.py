"""Running the Alembic migrations from code (``lanemap migrate``, the embedded server's start,
the tests): the same migrations build the schema on SQLite and on PostgreSQL with PostGIS."""

from __future__ import annotations

from pathlib import Path

from alembic.config import Config
from sqlalchemy import Connection

from alembic import command

REPO = Path(__file__).resolve().parents[2]


def alembic_config(url: str | None = None, connection: Connection | None = None) -> Config:
    cfg = Config(str(REPO / "alembic.ini"))
    cfg.set_main_option("script_location", str(REPO / "alembic"))
    cfg.attributes["url"] = url
    cfg.attributes["connection"] = connection
    cfg.attributes["configure_logging"] = False
    return cfg


def upgrade(url: str | None = None, connection: Connection | None = None) -> None:
    """Brings the database at ``url`` (or on ``connection``) to the newest revision."""
    command.upgrade(alembic_config(url, connection), "head")
