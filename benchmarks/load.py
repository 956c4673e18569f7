"""The API under load, on PostGIS and Redis: map readers and uploaders at the same time.

    python benchmarks/load.py [--readers 200] [--uploaders 20] [--seconds 60]
        [--upload-mb 50] [--lanes 1000000] [--think-s 1.0]
        [--warmup-s 10] [--baseline-s 20] [--api-processes 1]
        [--postgres postgresql://postgres@127.0.0.1:5432/postgres]
        [--redis redis://127.0.0.1:6379/12]

The map is benchmarks/map_query.py's (``--lanes`` lane lines along 2 km drives, built once
and kept under benchmarks/.data). The API runs as its own processes (``lanemap serve
--no-workers --processes N``; no worker takes the queued segments, so the load is the API's
alone).

- Readers: ``--readers`` clients, each on its own keep-alive connection, asking
  ``/map/lanes`` for a random box of about 1 km and then waiting ``--think-s`` (±50 %, a person
  panning a map) before the next; one process of asyncio streams.
- Uploaders: ``--uploaders`` clients, each with its own API key, uploading a real H.264 video
  of ``--upload-mb`` MB (benchmarks/upload.py's: 1280x720 noise) and its GPS track over
  and over (each key's first upload is a new segment, the later ones duplicates: every byte
  is still received, hashed and written, and the disk holds one copy); another process.

Prints requests/s, p50/p99 latency and errors of each, and the API's resident memory
(sampled every 0.5 s: at the start of the load, its peak, and at the end).
"""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import multiprocessing as mp
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

# This folder off the path (benchmarks/calibration.py would shadow the package); the sibling
# scripts are loaded from their files.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402

from mapping_service.cli.http_client import LaneMapClient  # noqa: E402
from mapping_service.contributors.keys import create_key  # noqa: E402
from mapping_service.core.database import make_engine, session_factory, unit_of_work  # noqa: E402

DATA = Path(__file__).parent / ".data" / "load"


def _sibling(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


clients, map_query, upload = (_sibling(n) for n in ("load_clients", "map_query", "upload"))


def _boxes() -> list[str]:
    return [
        f"{b.min_lon},{b.min_lat},{b.max_lon},{b.max_lat}" for b in map_query.boxes(1000.0, 500, 7)
    ]


def _readers(port, n, seconds, think_s, queue):
    bxs = _boxes()
    out: list = []

    async def run():
        until = time.monotonic() + seconds
        await asyncio.gather(
            *(clients.reader_loop(port, bxs, until, think_s, out, seed) for seed in range(n))
        )

    asyncio.run(run())
    queue.put(out)


def _uploaders(port, keys, video, gps, seconds, queue):
    body = clients.multipart(Path(video).read_bytes(), Path(gps).read_bytes())
    out: list = []

    async def run():
        until = time.monotonic() + seconds
        await asyncio.gather(*(clients.uploader_loop(port, k, body, until, out) for k in keys))

    asyncio.run(run())
    queue.put(out)


def _rss_mb(pid: int) -> float:
    """Resident memory of the process and its children (the API's processes), MB."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except FileNotFoundError:  # it ended meanwhile
            continue
    return total


def _served(port: int) -> dict[float, float]:
    """The API's own count of /map/lanes answers by latency bucket (upper bound, s), read from
    /metrics (one process: with several, each scrape reaches one of them)."""
    import urllib.request

    text = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=30).read().decode()
    out: dict[float, float] = {}
    for line in text.splitlines():
        if line.startswith("lanemap_http_request_duration_seconds_bucket") and (
            'route="/map/lanes"' in line and 'status="200"' in line
        ):
            le = line.split('le="')[1].split('"')[0]
            out[float(le)] = out.get(float(le), 0.0) + float(line.rsplit(" ", 1)[1])
    return out


def _within(before: dict, after: dict, bound_s: float) -> float:
    """The share of the answers between two scrapes that the API served within ``bound_s``."""
    total = after[float("inf")] - before.get(float("inf"), 0.0)
    return (after[bound_s] - before.get(bound_s, 0.0)) / total if total else float("nan")


def _row(name: str, results: list, seconds: float) -> dict:
    lat = np.array([t for t, s in results if s and s < 400]) * 1e3
    errors = sum(1 for _, s in results if not s or s >= 400)
    p50, p99 = np.percentile(lat, [50, 99]) if len(lat) else (np.nan, np.nan)
    return {
        "name": name,
        "n": len(results),
        "rps": len(results) / seconds,
        "p50": p50,
        "p99": p99,
        "errors": errors,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--readers", type=int, default=200)
    ap.add_argument("--uploaders", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--warmup-s", type=float, default=10.0, help="readers, not counted")
    ap.add_argument("--baseline-s", type=float, default=20.0, help="readers alone, first")
    ap.add_argument("--upload-mb", type=int, default=50)
    ap.add_argument("--lanes", type=int, default=1_000_000)
    ap.add_argument("--think-s", type=float, default=1.0)
    ap.add_argument("--postgres", default="postgresql://postgres@127.0.0.1:5432/postgres")
    ap.add_argument("--redis", default="redis://127.0.0.1:6379/12")
    ap.add_argument("--port", type=int, default=8791)
    ap.add_argument("--api-processes", type=int, default=1)
    args = ap.parse_args()

    url = map_query.prepare("postgis", args.lanes, args.postgres)
    video = DATA / f"video-{args.upload_mb}mb.mp4"
    if not video.exists():
        DATA.mkdir(parents=True, exist_ok=True)
        upload.make_video(video, args.upload_mb)  # and its track beside it
    gps = video.with_name(video.stem + ".csv")
    with unit_of_work(session_factory(make_engine(url))) as s:
        keys = [create_key(s, f"load-{i}", ["upload"]).key for i in range(args.uploaders)]
    env = {
        **os.environ,
        "LANEMAP_DATABASE_URL": url,
        "LANEMAP_BROKER_URL": args.redis,
        "LANEMAP_DATA_DIR": str(DATA / "api"),
    }
    lanemap = str(Path(sys.executable).parent / "lanemap")
    api = subprocess.Popen(
        [
            lanemap,
            "serve",
            "--no-workers",
            "--port",
            str(args.port),
            "--processes",
            str(args.api_processes),
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rows, memory = [], []
    try:
        client = LaneMapClient(f"http://127.0.0.1:{args.port}")
        client.wait_ready(60)
        sample = [client.http.get("/map/lanes", params={"bbox": b, "limit": 1000}).json()
                  for b in _boxes()[:20]]  # fmt: skip
        features = float(np.median([len(fc["features"]) for fc in sample]))
        assert features > 0, "the benchmark map publishes nothing"
        ctx = mp.get_context("fork")
        q = ctx.Queue()
        warm = ctx.Process(
            target=_readers, args=(args.port, args.readers, args.warmup_s, args.think_s, q)
        )
        warm.start()
        q.get()  # not counted: connections opened, caches and pools filled
        warm.join()
        base = ctx.Process(
            target=_readers, args=(args.port, args.readers, args.baseline_s, args.think_s, q)
        )
        base.start()
        rows.append(_row("map readers alone", q.get(), args.baseline_s))
        base.join()
        sampling, start_rss = threading.Event(), _rss_mb(api.pid)

        def sample():
            while not sampling.wait(0.5):
                memory.append(_rss_mb(api.pid))

        threading.Thread(target=sample, daemon=True).start()
        readers = ctx.Process(
            target=_readers, args=(args.port, args.readers, args.seconds, args.think_s, q)
        )
        ups = ctx.Process(
            target=_uploaders, args=(args.port, keys, str(video), str(gps), args.seconds, q)
        )
        served_before = _served(args.port) if args.api_processes == 1 else None
        readers.start()
        ups.start()
        first, second = q.get(), q.get()
        readers.join()
        ups.join()
        sampling.set()
        # The readers' results are (latency, status) of GETs; tell them apart by count.
        read, up = (first, second) if len(first) > len(second) else (second, first)
        rows.append(_row("map readers, with uploads", read, args.seconds))
        rows.append(_row(f"uploaders of {video.stat().st_size / 1e6:.0f} MB", up, args.seconds))
        end_rss = _rss_mb(api.pid)
        served_after = _served(args.port) if served_before is not None else None
    finally:
        api.terminate()
        api.wait(timeout=60)
    mb_s = rows[-1]["n"] * video.stat().st_size / 1e6 / args.seconds
    print(
        f"\n{args.readers} readers (1 km boxes, think {args.think_s} s) and {args.uploaders} "
        f"uploaders for {args.seconds:.0f} s, {args.api_processes} API process(es), on PostGIS "
        f"({args.lanes} lanes; {features:.0f} features per answer, median) and Redis\n"
    )
    print("| clients | requests | requests/s | p50 (ms) | p99 (ms) | errors |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['name']} | {r['n']} | {r['rps']:.1f} | {r['p50']:.1f} | {r['p99']:.1f} | "
            f"{r['errors']} |"
        )
    print(
        f"\nuploaded {mb_s:.0f} MB/s; API resident memory: {start_rss:.0f} MB at the start of "
        f"the load, {max(memory, default=end_rss):.0f} MB at its peak, {end_rss:.0f} MB at "
        "the end"
    )
    if served_after is not None:
        share = _within(served_before, served_after, 0.1)
        print(
            f"the API's own timing (its /metrics) of the map answers under uploads: {share:.1%} "
            "within 100 ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
