"""Alembic's environment: the URL comes from the caller (``mapping_service.core.migrations``) or
from the service's settings; migrations run online, one transaction each."""

from logging.config import fileConfig

from alembic import context
from mapping_service.core.database import make_engine
from mapping_service.core.settings import get_settings
from mapping_service.core.tables import Base

config = context.config
if config.config_file_name and config.attributes.get("configure_logging", True):
    fileConfig(config.config_file_name, disable_existing_loggers=False)

url = config.attributes.get("url") or get_settings().resolved_database_url
connection = config.attributes.get("connection")


def run(conn) -> None:
    context.configure(connection=conn, target_metadata=Base.metadata, render_as_batch=True)
    with context.begin_transaction():
        context.run_migrations()


if connection is not None:
    run(connection)
else:
    engine = make_engine(url)
    with engine.connect() as conn:
        run(conn)
    engine.dispose()
