"""The clients of benchmarks/load.py: map readers and uploaders as asyncio streams (HTTP/1.1
by hand, so that the clients spend as little of the shared CPU as a client can)."""

from __future__ import annotations

import asyncio
import random
import time

#: The readers' buffer: a whole answer (about 600 kB), so that reading one is not paused and
#: resumed in 64 kB steps (asyncio's default), which costs the client more than the server.
LIMIT = 4 * 1024 * 1024


async def _response(reader: asyncio.StreamReader) -> tuple[int, bytes]:
    head = await reader.readuntil(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    length = next(int(x.split(":", 1)[1]) for x in lines if x.lower().startswith("content-length"))
    return status, await reader.readexactly(length)


async def reader_loop(
    port: int, boxes: list[str], until: float, think_s: float, out: list, seed: int
):
    """Appends (latency s, status) per request until ``until`` (monotonic). Each reader has
    its own ``seed``: readers that waited alike would ask all at once, in bursts."""
    r, w = await asyncio.open_connection("127.0.0.1", port, limit=LIMIT)
    rnd = random.Random(seed)
    await asyncio.sleep(rnd.uniform(0, think_s))  # readers do not start in step
    while time.monotonic() < until:
        box = rnd.choice(boxes)
        request = f"GET /map/lanes?bbox={box}&limit=1000 HTTP/1.1\r\nHost: x\r\n\r\n".encode()
        t = time.perf_counter()
        status = 0
        for _ in range(2):  # a kept-alive connection the server closed is opened anew, once
            try:
                w.write(request)
                status, _ = await _response(r)
                break
            except (OSError, asyncio.IncompleteReadError):
                w.close()
                r, w = await asyncio.open_connection("127.0.0.1", port, limit=LIMIT)
        out.append((time.perf_counter() - t, status))
        await asyncio.sleep(think_s * rnd.uniform(0.5, 1.5))
    w.close()


def multipart(video: bytes, gps: bytes, boundary: str = "lanemaploadboundary") -> list[bytes]:
    """The body as a few large pieces (the video is sent as it lies in memory)."""

    def part(name: str, filename: str) -> bytes:
        return (
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; '
            f'filename="{filename}"\r\n\r\n'
        ).encode()

    return [
        part("video", "video.mp4"),
        video,
        b"\r\n",
        part("gps", "gps.csv"),
        gps,
        f"\r\n--{boundary}--\r\n".encode(),
    ]


async def uploader_loop(port: int, key: str, body: list[bytes], until: float, out: list):
    chunk = 1024 * 1024
    length = sum(len(b) for b in body)
    while time.monotonic() < until:
        t = time.perf_counter()
        try:
            r, w = await asyncio.open_connection("127.0.0.1", port, limit=LIMIT)
            w.write(
                (
                    f"POST /segments HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {key}\r\n"
                    "Content-Type: multipart/form-data; boundary=lanemaploadboundary\r\n"
                    f"Content-Length: {length}\r\n\r\n"
                ).encode()
            )
            for piece in body:
                view = memoryview(piece)
                for i in range(0, len(view), chunk):
                    w.write(view[i : i + chunk])
                    await w.drain()
            status, _ = await _response(r)
            w.close()
        except (OSError, asyncio.IncompleteReadError):
            status = 0
        out.append((time.perf_counter() - t, status))
