"""The service under test on real back ends: SQLite files by default, PostgreSQL + PostGIS
when ``LANEMAP_TEST_DATABASE_URL`` is set, and a real Celery broker (Redis when
``LANEMAP_TEST_BROKER_URL`` is set, else kombu's SQLAlchemy transport on a SQLite file).
The schema is built by the Alembic migrations; each test runs inside a transaction that is
rolled back, the service's own commits becoming savepoints."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import sessionmaker

from mapping_service.api.app import create_app
from mapping_service.contributors.keys import create_key
from mapping_service.core.database import engine_for, make_engine
from mapping_service.core.migrations import upgrade
from mapping_service.core.queue import CeleryDispatcher, make_celery
from mapping_service.core.settings import Settings
from mapping_service.workers.context import WorkerContext
from tests.backends import env_or_fallback
from tests.service.live import LiveEnvironment
from tests.service.postgres import drop_database, fresh_database

FAKE_DETECTOR = "tests.service.fake_detector:FakeLaneDetector"


@pytest.fixture(scope="session")
def database_url(tmp_path_factory):
    sqlite = f"sqlite:///{tmp_path_factory.mktemp('db') / 'lanemap.sqlite'}"
    admin_url = env_or_fallback("LANEMAP_TEST_DATABASE_URL", "")
    url = fresh_database(admin_url) if admin_url else sqlite
    upgrade(url)
    yield url
    if admin_url:
        engine_for(url).dispose()
        drop_database(admin_url, url)


@pytest.fixture(scope="session")
def engine(database_url):
    eng = make_engine(database_url)
    yield eng
    eng.dispose()


@pytest.fixture
def broker_url(tmp_path) -> str:
    return env_or_fallback(
        "LANEMAP_TEST_BROKER_URL", f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}"
    )


@pytest.fixture
def settings(tmp_path, database_url, broker_url) -> Settings:
    return Settings(
        data_dir=tmp_path / "data",
        database_url=database_url,
        broker_url=broker_url,
        lane_detector_factory=FAKE_DETECTOR,
        # Every frame's detections stored as they come: the fake sees the same two straight
        # lines in every frame, which through the test segment's corner disagree from frame
        # to frame and which tracking would mostly drop. test_workers turns it on to test it.
        lane_tracking=False,
        _env_file=None,
    )


@dataclass
class Service:
    client: TestClient
    settings: Settings
    sessions: sessionmaker
    ctx: WorkerContext
    celery: object
    key: str
    other_key: str

    def auth(self, key: str | None = None) -> dict:
        return {"Authorization": f"Bearer {key or self.key}"}

    def queued(self, queue: str) -> list[tuple[str, list]]:
        """Drains ``queue`` on the real broker: (task name, args) of each message."""
        out = []
        with self.celery.connection_for_read() as conn:
            q = conn.SimpleQueue(queue)
            while True:
                try:
                    msg = q.get(block=False)
                except q.Empty:
                    break
                out.append((msg.headers["task"], msg.payload[0]))
                msg.ack()
            q.close()
        return out


@pytest.fixture
def service(engine, settings):
    """The app and a worker context sharing one connection whose transaction is rolled back."""
    conn = engine.connect()
    outer = conn.begin()
    sessions = sessionmaker(
        bind=conn, join_transaction_mode="create_savepoint", expire_on_commit=False
    )
    with sessions() as s:
        key, other = create_key(s, "tester").key, create_key(s, "someone else").key
        s.commit()
    celery = make_celery(settings)
    dispatcher = CeleryDispatcher(celery)
    app = create_app(settings, dispatcher)
    app.state.lanemap.sessions = sessions
    ctx = WorkerContext(settings, sessions, app.state.lanemap.store, dispatcher)
    with TestClient(app, raise_server_exceptions=False) as client:
        svc = Service(client, settings, sessions, ctx, celery, key, other)
        yield svc
        with celery.connection_for_write() as c:
            for queue in ("calibration", "lanes", "map"):
                c.default_channel.queue_purge(queue)
    outer.rollback()
    conn.close()


def blob_files(settings: Settings) -> list[Path]:
    """Every file of the blob store (temporary ones included)."""
    return sorted(p for p in settings.blob_dir.rglob("*") if p.is_file())


def row_count(service: Service, table: str) -> int:
    with service.sessions() as s:
        return s.execute(text(f"SELECT count(*) FROM {table}")).scalar_one()


@pytest.fixture
def live(tmp_path):
    """Makes ``LiveEnvironment`` s (processes started as docker-compose starts them); each is
    closed at the end of the test."""
    envs = []

    def make(**extra):
        envs.append(LiveEnvironment(tmp_path, **extra))
        return envs[-1]

    yield make
    for e in envs:
        e.close()
