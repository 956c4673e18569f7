"""Helpers for the tests that run the service as separate processes, started with the same
``lanemap`` commands docker-compose runs, on a database of their own (a fresh PostgreSQL
database when ``LANEMAP_TEST_DATABASE_URL`` is set, else a SQLite file)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from tests.backends import env_or_fallback
from tests.service.postgres import drop_database, fresh_database

REPO = Path(__file__).resolve().parents[2]
LANEMAP = str(Path(sys.executable).parent / "lanemap")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LiveEnvironment:
    """Environment variables for a fresh database, broker and data folder; ``close`` drops
    the database and stops every process still running."""

    def __init__(self, tmp: Path, broker_db: int = 13, **extra: str):
        admin_url = env_or_fallback("LANEMAP_TEST_DATABASE_URL", "")
        self.admin_url = admin_url
        if "LANEMAP_DATABASE_URL" in extra:  # a database of the test's own (it cleans up)
            db_url, self.admin_url = extra["LANEMAP_DATABASE_URL"], None
        elif admin_url:
            db_url = fresh_database(admin_url, "lanemap_live")
        else:
            db_url = f"sqlite:///{tmp / 'live.sqlite'}"
        broker = env_or_fallback("LANEMAP_TEST_BROKER_URL", "")
        if broker:  # a database index of its own (``broker_db``), emptied first
            broker = broker.rpartition("/")[0] + f"/{broker_db}"
            import redis

            redis.Redis.from_url(broker).flushdb()
        self.env = {
            **os.environ,
            "LANEMAP_DATA_DIR": str(tmp / "data"),
            "LANEMAP_DATABASE_URL": db_url,
            "LANEMAP_BROKER_URL": broker or f"sqla+sqlite:///{tmp / 'broker.sqlite'}",
            "PYTHONPATH": str(REPO),
            **extra,
        }
        self.logs = tmp
        self.processes: list[subprocess.Popen] = []

    @property
    def database_url(self) -> str:
        return self.env["LANEMAP_DATABASE_URL"]

    def run(self, *args: str) -> str:
        done = subprocess.run(
            [LANEMAP, *args], env=self.env, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr[-3000:]
        return done.stdout

    def start(self, name: str, *args: str) -> subprocess.Popen:
        log = (self.logs / f"{name}.log").open("ab")
        p = subprocess.Popen([LANEMAP, *args], env=self.env, stdout=log, stderr=log, cwd=REPO)
        self.processes.append(p)
        return p

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")[-4000:]

    def close(self) -> None:
        for p in self.processes:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.processes:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        if self.admin_url:
            drop_database(self.admin_url, self.database_url)


def api_key(env: LiveEnvironment, *scopes: str) -> str:
    args = ["--scopes", ",".join(scopes)] if scopes else []
    return env.run("keys", "create", "live", *args).strip().splitlines()[-1]


def start_api(env: LiveEnvironment, name: str = "api"):
    """``lanemap serve --no-workers`` on a free port, ready; a client of it with a new key."""
    from mapping_service.cli.http_client import LaneMapClient

    port = free_port()
    env.start(name, "serve", "--no-workers", "--host", "127.0.0.1", "--port", str(port))
    client = LaneMapClient(f"http://127.0.0.1:{port}", api_key(env))
    client.wait_ready(timeout_s=60)
    return client


def map_a_segment(env: LiveEnvironment, folder: Path, device_id: str):
    """The service started as docker-compose starts it (migrated; the API, a calibration
    worker and a lane worker) and the simulator segment in ``folder`` uploaded over HTTP with
    its recording time and taken to ``mapped``; a client of the API and the segment's id."""
    env.run("migrate")
    client = start_api(env)
    env.start("calibration-worker", "worker", "--queues", "calibration")
    env.start("lane-worker", "worker", "--queues", "lanes,map")
    started = json.loads((folder / "gps_truth.json").read_text())["recorded_at"]
    r = client.upload(
        folder / "video.mp4", folder / "gps.gpx", device_id=device_id, recorded_at=started
    )
    assert r.status_code == 202, r.text
    seg_id = r.json()["id"]
    final = client.wait(seg_id, timeout_s=600)
    assert final["status"] == "mapped", (
        final, env.log("calibration-worker"), env.log("lane-worker"),
    )  # fmt: skip
    return client, seg_id


def wait_for(condition, timeout_s: float, what: str, every_s: float = 0.2):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(every_s)
    raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
