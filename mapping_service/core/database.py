"""Engines and sessions. SQLite (the embedded default) runs in WAL mode with a busy timeout,
since the API and the workers write to the same file from different processes, and its
transactions are begun by SQLAlchemy (``BEGIN IMMEDIATE``) rather than by the driver: the
driver's own handling breaks savepoints, and a deferred transaction that reads and then writes
can fail at once when another process writes meanwhile."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 30_000
POOL_SIZE = 20


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    dbapi_connection.isolation_level = None  # the driver begins nothing itself
    cur = dbapi_connection.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})
        event.listen(engine, "connect", _sqlite_pragmas)
        event.listen(engine, "begin", lambda conn: conn.exec_driver_sql("BEGIN IMMEDIATE"))
        return engine
    if url.startswith("postgresql://"):
        url = "postgresql+psycopg://" + url.removeprefix("postgresql://")
    # The service's queries are short and bounded (a capped box, a page of at most 1000 rows):
    # JIT compilation and parallel workers cost more than they save on them. Measured on the
    # 5 km box of benchmarks/map_query.py: 101 ms with both (17 ms of it JIT, the rest mostly
    # starting the workers) against 16 ms of work.
    options = "-c jit=off -c max_parallel_workers_per_gather=0"
    # Connections past ``pool_size`` are closed when given back, so bursts of concurrent map
    # reads above it would connect anew each time (a backend process started and
    # authenticated, milliseconds of both processes' time): the pool keeps as many as the
    # API's thread pool can use at once in practice.
    return create_engine(
        url, pool_pre_ping=True, pool_size=POOL_SIZE, max_overflow=10,
        connect_args={"options": options},
    )  # fmt: skip


@lru_cache
def engine_for(url: str) -> Engine:
    """One engine (and connection pool) per database URL and process."""
    return make_engine(url)


def session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


@contextmanager
def unit_of_work(factory: sessionmaker[Session]) -> Iterator[Session]:
    """A session committed at the end of the block (the request or task boundary) and rolled
    back if it raises."""
    with factory() as session:
        try:
            yield session
            session.commit()
        except BaseException:
            session.rollback()
            raise
