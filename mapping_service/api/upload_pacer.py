"""A cap on how fast one API process reads uploads, all of them together: bulk ingest then
leaves CPU to the map's readers (received bytes cost the process time to parse, hash and
write; an upload that waits is held back by TCP, not buffered). ``LANEMAP_UPLOAD_BYTES_PER_S``;
0 reads as fast as the machine allows."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator

BURST_S = 0.05


class UploadPacer:
    def __init__(self, bytes_per_s: float):
        self.rate = float(bytes_per_s)
        self._next = 0.0  # when the bytes taken so far are paid for (monotonic)

    def delay(self, n: int, now: float) -> float:
        """Seconds to wait, at ``now``, before ``n`` more bytes fit under the rate (a burst
        of ``BURST_S`` of them is let through at once)."""
        if self.rate <= 0:
            return 0.0
        self._next = max(self._next, now) + n / self.rate
        return max(0.0, self._next - now - BURST_S)

    async def take(self, n: int) -> None:
        wait = self.delay(n, time.monotonic())
        if wait > 0:
            await asyncio.sleep(wait)

    def paced(self, body: AsyncIterator[bytes]) -> AsyncIterator[bytes]:
        """``body`` read no faster than the rate (itself, with no cap)."""
        return self._paced(body) if self.rate > 0 else body

    async def _paced(self, body: AsyncIterator[bytes]) -> AsyncIterator[bytes]:
        async for chunk in body:
            await self.take(len(chunk))
            yield chunk
