"""Per-key request rates and daily upload bytes, counted where every API process sees the
same numbers: Redis in production (fixed windows, ``INCRBY`` with an expiry, so a count is
one round trip and needs no cleanup), and the process's own memory in the embedded default
(one API process). Past a limit the caller gets a 429 with ``Retry-After``."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Protocol

log = logging.getLogger(__name__)
DAY_S = 86_400


class LimitExceededError(Exception):
    def __init__(self, message: str, retry_after_s: int):
        super().__init__(message)
        self.retry_after_s = max(1, int(retry_after_s))


class Counters(Protocol):
    def add(self, key: str, amount: int, window_s: int, now: float) -> int:
        """Adds ``amount`` to ``key``'s count in the window holding ``now``; the new count."""
        ...


class MemoryCounters:
    def __init__(self):
        self._counts: dict[tuple[str, int], int] = {}
        self._lock = threading.Lock()

    def add(self, key: str, amount: int, window_s: int, now: float) -> int:
        window = int(now // window_s)
        with self._lock:
            if len(self._counts) > 100_000:  # windows long past: drop them all at once
                self._counts = {k: v for k, v in self._counts.items() if k[1] >= window}
            count = self._counts.get((key, window), 0) + amount
            self._counts[(key, window)] = count
            return count


class RedisCounters:
    """Counts in Redis. While Redis is away the limits are not enforced (each count reads 0,
    with a warning at most every ``WARN_EVERY_S``): a counter outage must not take the map
    and the uploads down with it; keys and scopes, in the database, still hold."""

    WARN_EVERY_S = 30.0

    def __init__(self, url: str):
        import redis

        self.errors = redis.RedisError
        self.redis = redis.Redis.from_url(url, socket_timeout=1, socket_connect_timeout=1)
        self._warned = 0.0

    def add(self, key: str, amount: int, window_s: int, now: float) -> int:
        name = f"lanemap:limit:{key}:{int(now // window_s)}"
        pipe = self.redis.pipeline()
        pipe.incrby(name, amount)
        pipe.expire(name, window_s + 60)
        try:
            return int(pipe.execute()[0])
        except self.errors as err:
            if time.monotonic() - self._warned > self.WARN_EVERY_S:
                self._warned = time.monotonic()
                log.warning("rate limits not enforced: Redis is unreachable (%s)", err)
            return 0


def counters_for(url: str) -> Counters:
    return RedisCounters(url) if url.startswith(("redis://", "rediss://")) else MemoryCounters()


@dataclass
class Limits:
    counters: Counters
    requests_per_minute: int  # per key; 0: no limit
    daily_upload_bytes: int  # per key, UTC days; 0: no limit

    def request(self, key_id: str, now: float | None = None) -> None:
        """Counts one request of the key (``key_id``: its prefix, never reused, unlike a row
        id after a database is rebuilt); raises once the minute's allowance is spent."""
        if not self.requests_per_minute:
            return
        now = time.time() if now is None else now
        if self.counters.add(f"req:{key_id}", 1, 60, now) > self.requests_per_minute:
            raise LimitExceededError(
                f"more than {self.requests_per_minute} requests a minute with this key",
                60 - now % 60,
            )

    def upload_bytes(self, key_id: str, amount: int, now: float | None = None) -> None:
        """Counts ``amount`` uploaded bytes of the key (every byte received, accepted or not);
        raises once the day's quota is passed."""
        if not self.daily_upload_bytes:
            return
        now = time.time() if now is None else now
        if self.counters.add(f"bytes:{key_id}", amount, DAY_S, now) > (self.daily_upload_bytes):
            raise LimitExceededError(
                f"this key's daily upload quota of {self.daily_upload_bytes} bytes is used up "
                "(it renews at 00:00 UTC)",
                DAY_S - now % DAY_S,
            )
