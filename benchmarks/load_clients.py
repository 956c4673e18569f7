"""The clients of benchmarks/load.py: map readers and uploaders as asyncio streams (HTTP/1.1
by hand, so that the clients spend as little of the shared CPU as a client can), and the
upload itself (a real H.264 video of a given size with a GPS track that covers it)."""

from __future__ import annotations

import asyncio
import random
import time
from pathlib import Path

import av
import numpy as np

#: The readers' buffer: a whole answer (about 600 kB), so that reading one is not paused and
#: resumed in 64 kB steps (asyncio's default), which costs the client more than the server.
LIMIT = 4 * 1024 * 1024


def make_upload(folder: Path, megabytes: int) -> tuple[Path, Path]:
    """``video.mp4`` (640x480 noise, lossless H.264, so each frame is large) of at least
    ``megabytes`` MB and ``gps.csv`` covering it; made once."""
    video, gps = folder / f"video-{megabytes}mb.mp4", folder / f"gps-{megabytes}mb.csv"
    if video.exists() and gps.exists():
        return video, gps
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    frames = 0
    with av.open(str(video), "w", format="mp4") as out:
        stream = out.add_stream("libx264", rate=10, options={"crf": "0", "preset": "ultrafast"})
        stream.width, stream.height, stream.pix_fmt = 640, 480, "yuv420p"
        size = 0
        while size < megabytes * 1e6:
            img = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                size += packet.size
                out.mux(packet)
            frames += 1
        for packet in stream.encode():
            out.mux(packet)
    t = np.arange(0.0, frames / 10 + 1.0, 0.1)
    rows = [f"{s:.2f},{52.0 + 1e-4 * s:.7f},{5.0:.7f}" for s in t]
    gps.write_text("t,lat,lon\n" + "\n".join(rows) + "\n")
    return video, gps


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
