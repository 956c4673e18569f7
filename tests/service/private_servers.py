"""A Redis and a PostgreSQL of a test's own, on free ports, that the test may kill and start
again (the machine's shared servers are never restarted): real servers, started from the
machine's binaries, with their data on disk so that a restart keeps it."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from tests.backends import missing
from tests.service.live import free_port


class PrivateRedis:
    """Appends every write to its log before answering (``appendfsync always``), as a broker
    that must not lose queued jobs on a crash is configured."""

    def __init__(self, tmp: Path):
        if shutil.which("redis-server") is None:
            missing("no redis-server on this machine")
        self.dir, self.port = tmp / "redis", free_port()
        self.dir.mkdir()
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        argv = ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1",
                "--dir", str(self.dir), "--appendonly", "yes", "--appendfsync", "always",
                "--save", ""]  # fmt: skip
        log = (self.dir / "redis.log").open("ab")
        self.proc = subprocess.Popen(argv, stdout=log, stderr=log)
        import redis

        client = redis.Redis(port=self.port, socket_connect_timeout=0.5)
        for _ in range(100):
            try:
                if client.ping():
                    return
            except redis.ConnectionError:
                time.sleep(0.1)
        raise RuntimeError("the private redis did not start")

    def kill(self) -> None:
        """A crash: SIGKILL, no shutdown."""
        self.proc.kill()
        self.proc.wait(timeout=10)

    def close(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.kill()


def _pg_bin(name: str) -> str:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}")) or [shutil.which(name)]
    if not found[-1]:
        missing(f"no PostgreSQL {name} on this machine")
    return found[-1]


class PrivatePostgres:
    """A cluster of its own (trust authentication, as the machine's), run as the ``postgres``
    user when the tests run as root (PostgreSQL refuses to run as root)."""

    def __init__(self):
        initdb = _pg_bin("initdb")
        # The service's migrations need PostGIS in this server's own installation.
        share = Path(initdb).parents[4] / "share" / "postgresql" / Path(initdb).parents[1].name
        if not (share / "extension" / "postgis.control").is_file():
            missing(f"PostgreSQL has no PostGIS here ({share}/extension): apt-get install "
                    "postgresql-15-postgis-3")  # fmt: skip
        self.dir = Path(tempfile.mkdtemp(prefix="lanemap-pg-"))
        self.port = free_port()
        self.as_user = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        if self.as_user:
            shutil.chown(self.dir, "postgres")
        self._pg(_pg_bin("initdb"), "-D", str(self.dir / "data"), "-A", "trust", "-U",
                 "postgres", "--no-sync")  # fmt: skip

    def _pg(self, *argv: str) -> None:
        done = subprocess.run([*self.as_user, *argv], capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            raise RuntimeError(f"{argv[0]} failed: {done.stderr[-2000:]}")

    @property
    def url(self) -> str:
        return f"postgresql://postgres@127.0.0.1:{self.port}/postgres"

    def start(self) -> None:
        opts = f"-p {self.port} -k {self.dir} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._pg(_pg_bin("pg_ctl"), "-D", str(self.dir / "data"), "-o", opts,
                 "-l", str(self.dir / "pg.log"), "-w", "start")  # fmt: skip

    def stop(self) -> None:
        """An immediate stop: every connection cut, as in a crash or a failover."""
        self._pg(_pg_bin("pg_ctl"), "-D", str(self.dir / "data"), "-m", "immediate", "-w", "stop")

    def close(self) -> None:
        subprocess.run([*self.as_user, _pg_bin("pg_ctl"), "-D", str(self.dir / "data"), "-m",
                        "immediate", "stop"], capture_output=True)  # fmt: skip
        shutil.rmtree(self.dir, ignore_errors=True)
