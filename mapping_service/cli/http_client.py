"""A small client of the LaneMap API (used by ``lanemap demo``, the end-to-end test and the
benchmarks): uploads stream the files from disk, and waiting polls the status."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import httpx

from mapping_service.segments.status import FINAL


class LaneMapClient:
    def __init__(self, url: str, key: str | None = None, timeout_s: float = 600.0):
        self.url, self.key = url.rstrip("/"), key
        headers = {"Authorization": f"Bearer {key}"} if key else {}
        self.http = httpx.Client(base_url=url, headers=headers, timeout=timeout_s)

    def close(self) -> None:
        self.http.close()

    def ready(self) -> bool:
        try:
            return self.http.get("/readyz", timeout=2.0).status_code == 200
        except httpx.HTTPError:
            return False

    def wait_ready(self, timeout_s: float = 60.0, alive: Callable[[], bool] | None = None) -> None:
        """Waits until the service answers ``/readyz``; ``alive`` (a server process this
        client started) ends the wait early with a ``RuntimeError`` when it says False."""
        end = time.monotonic() + timeout_s
        while not self.ready():
            if alive is not None and not alive():
                raise RuntimeError(
                    f"the service for {self.http.base_url} stopped before it was ready"
                )
            if time.monotonic() > end:
                raise TimeoutError(f"the service at {self.http.base_url} did not become ready")
            time.sleep(0.25)

    def upload(self, video: Path, gps: Path, **fields: str) -> httpx.Response:
        with Path(video).open("rb") as v, Path(gps).open("rb") as g:
            files = {"video": (Path(video).name, v, "video/mp4"), "gps": (Path(gps).name, g)}
            return self.http.post("/segments", files=files, data=fields)

    def status(self, segment_id: str) -> dict:
        r = self.http.get(f"/segments/{segment_id}")
        r.raise_for_status()
        return r.json()

    def wait(
        self,
        segment_id: str,
        timeout_s: float = 900.0,
        on_status: Callable[[dict], None] | None = None,
    ) -> dict:
        end = time.monotonic() + timeout_s
        while True:
            st = self.status(segment_id)
            if on_status:
                on_status(st)
            if st["status"] in FINAL:
                return st
            if time.monotonic() > end:
                raise TimeoutError(f"segment {segment_id} is still {st['status']}")
            time.sleep(0.5)
