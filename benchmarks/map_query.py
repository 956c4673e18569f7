"""``/map/lanes`` latency over a large map, beside the raw SQL query's time in the same run.

    python benchmarks/map_query.py [--lanes 1000000] [--backends sqlite,postgis]
        [--postgres postgresql://postgres@127.0.0.1:5432/postgres] [--queries 200]

Fills a map of ``--lanes`` lane lines (45 m, 13 vertices each, end to end along 2 km drives
in a 40 x 40 km square; built once and kept under benchmarks/.data) on each back end through
the Alembic migrations, starts the API as its own process (``lanemap serve --no-workers``) and
times random boxes of about 1 km and 5 km: the repository's SQL alone (executed and fetched)
and the whole HTTP request (one page of at most 1000 lanes), each box once untimed first so
both read a warm cache. Prints the median number of features in the API's answer (one page,
counted from the body of every box's answer), p50/p99 of each, their ratio, and the API's time
per 100 of those features.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402
from sqlalchemy import text  # noqa: E402
from sqlalchemy.orm import Session  # noqa: E402

from mapping_service.cli.http_client import LaneMapClient  # noqa: E402
from mapping_service.core.database import make_engine  # noqa: E402
from mapping_service.core.migrations import upgrade  # noqa: E402
from mapping_service.map.repository import BBox, lanes_in_bbox  # noqa: E402

DATA = Path(__file__).parent / ".data" / "map"
LON0, LAT0, SIDE_M, M_PER_DEG_LAT = 5.0, 52.0, 40_000.0, 111_320.0
M_PER_DEG_LON = M_PER_DEG_LAT * np.cos(np.radians(LAT0))
PAGE = 1000
COLUMNS = "category, n_observations, n_contributors, confidence, updated_at, coordinates, "
COLUMNS += "min_lon, min_lat, max_lon, max_lat, published"


def lanes(n: int, seed: int = 0):
    """Rows of ``n`` lane lines of 45 m (13 vertices) laid end to end along gently curving
    drives of 2 km, drive after drive, as segments would add them to the map (so that the
    rows of one area are stored near one another, as they are in a real map)."""
    rng = np.random.default_rng(seed)
    per_drive, s = 45, np.linspace(0.0, 45.0, 13)
    for start in range(0, n, 50_000):
        k = min(50_000, n - start)
        drives = -(-k // per_drive)
        x0, y0 = rng.uniform(2000, SIDE_M - 2000, (2, drives))
        turn = np.cumsum(rng.normal(0, 0.05, (drives, per_drive)), 1)  # rad per lane
        heading = rng.uniform(0, 2 * np.pi, (drives, 1)) + turn
        step = 45.0 * np.stack([np.cos(heading), np.sin(heading)], -1)
        ends = np.cumsum(step, 1) - step  # each lane's start along its drive
        starts = ends.reshape(-1, 2)[:k] + np.repeat(np.stack([x0, y0], 1), per_drive, 0)[:k]
        hd = heading.reshape(-1)[:k, None]
        x, y = starts[:, :1] + s * np.cos(hd), starts[:, 1:] + s * np.sin(hd)
        lon, lat = LON0 + x / M_PER_DEG_LON, LAT0 + y / M_PER_DEG_LAT
        h = 40.0 + rng.normal(0, 0.5, (k, 1)) + 0.0 * s
        for i in range(k):
            coords = ",".join(f"[{a:.7f},{b:.7f},{c:.2f}]" for a, b, c in zip(lon[i], lat[i], h[i]))
            yield (
                1 + (start + i) % 20, 1, 1, 0.9, "2026-12-01T00:00:00+00:00", f"[{coords}]",
                lon[i].min(), lat[i].min(), lon[i].max(), lat[i].max(), True,
            )  # fmt: skip


def fill_sqlite(url: str, n: int) -> None:
    engine = make_engine(url)
    marks = ",".join("?" * 11)
    with engine.begin() as conn:
        cur = conn.connection.cursor()
        batch = []
        for row in lanes(n):
            batch.append(row)
            if len(batch) == 50_000:
                cur.executemany(f"INSERT INTO map_lanes ({COLUMNS}) VALUES ({marks})", batch)
                batch = []
        if batch:
            cur.executemany(f"INSERT INTO map_lanes ({COLUMNS}) VALUES ({marks})", batch)
    engine.dispose()


def fill_postgis(url: str, n: int) -> None:
    engine = make_engine(url)
    with engine.begin() as conn:
        cur = conn.connection.cursor()
        with cur.copy(f"COPY map_lanes ({COLUMNS}) FROM STDIN") as copy:
            for row in lanes(n):
                copy.write_row(row)
    with engine.connect() as conn:
        conn.execution_options(isolation_level="AUTOCOMMIT").execute(
            text("VACUUM ANALYZE map_lanes")
        )
    engine.dispose()


def _revision(url: str) -> str:
    engine = make_engine(url)
    with engine.connect() as c:
        rev = c.execute(text("SELECT version_num FROM alembic_version")).scalar_one()
    engine.dispose()
    return rev


def migrate_in_place(backend: str, url: str) -> None:
    """A map built by an older revision is migrated; on PostgreSQL the rewritten rows are
    then compacted (as an operator would after a migration that rewrites a whole table)."""
    before = _revision(url)
    upgrade(url)
    if backend == "postgis" and _revision(url) != before:
        engine = make_engine(url)
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as c:
            c.execute(text("VACUUM FULL ANALYZE map_lanes"))
        engine.dispose()


def prepare(backend: str, n: int, postgres: str) -> str:
    DATA.mkdir(parents=True, exist_ok=True)
    # A map filled before the fill set ``published`` (migration 0003) shows readers nothing.
    marker = DATA / f"{backend}-{n}-published.ready"
    if backend == "sqlite":
        url = f"sqlite:///{(DATA / f'map-{n}.sqlite').resolve()}"
    else:
        url = f"{postgres.rpartition('/')[0]}/lanemap_bench_{n}"
    if marker.exists():
        migrate_in_place(backend, url)
        return url
    t = time.perf_counter()
    if backend == "sqlite":
        Path(url.removeprefix("sqlite:///")).unlink(missing_ok=True)
    else:
        admin = make_engine(postgres)
        with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as c:
            c.execute(text(f"DROP DATABASE IF EXISTS {url.rpartition('/')[2]}"))
            c.execute(text(f"CREATE DATABASE {url.rpartition('/')[2]}"))
        admin.dispose()
    upgrade(url)
    (fill_sqlite if backend == "sqlite" else fill_postgis)(url, n)
    print(f"{backend}: {n} lanes stored in {time.perf_counter() - t:.0f} s", file=sys.stderr)
    marker.write_text("ok")
    return url


def boxes(side_m: float, k: int, seed: int) -> list[BBox]:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(side_m, SIDE_M - side_m, (2, k))
    dlon, dlat = side_m / M_PER_DEG_LON, side_m / M_PER_DEG_LAT
    lon, lat = LON0 + x / M_PER_DEG_LON, LAT0 + y / M_PER_DEG_LAT
    return [BBox(a, b, a + dlon, b + dlat) for a, b in zip(lon, lat)]


def start_api(url: str, port: int) -> subprocess.Popen:
    env = {**os.environ, "LANEMAP_DATABASE_URL": url, "LANEMAP_DATA_DIR": str(DATA / "api")}
    cmd = [
        str(Path(sys.executable).parent / "lanemap"),
        "serve",
        "--no-workers",
        "--port",
        str(port),
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    LaneMapClient(f"http://127.0.0.1:{port}").wait_ready(60)
    return proc


def measure(backend: str, url: str, queries: int, port: int) -> list[dict]:
    engine = make_engine(url)
    api = start_api(url, port)
    rows = []
    try:
        # The standard library's client: it reads a body in one call, where httpx's pure
        # Python parsing would add its own milliseconds to what is measured.
        client = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        for side in (1000.0, 5000.0):
            raw, full, counts = [], [], []
            for b in boxes(side, queries, seed=int(side)):
                with Session(engine) as s:
                    lanes_in_bbox(s, b, PAGE + 1)  # both timings below on a warm cache
                    t = time.perf_counter()
                    lanes_in_bbox(s, b, PAGE + 1)
                    raw.append(time.perf_counter() - t)
                bbox = f"{b.min_lon},{b.min_lat},{b.max_lon},{b.max_lat}"
                t = time.perf_counter()
                client.request("GET", f"/map/lanes?bbox={bbox}&limit={PAGE}")
                r = client.getresponse()
                body = r.read()
                full.append(time.perf_counter() - t)
                assert r.status == 200, body[:500]
                counts.append(len(json.loads(body)["features"]))  # the API's page, every box
            raw_ms, api_ms = np.array(raw) * 1e3, np.array(full) * 1e3
            feats = float(np.median(counts))
            rows.append({
                "backend": backend, "box": f"{side / 1000:.0f} km", "features": feats,
                "raw_p50": np.median(raw_ms), "raw_p99": np.percentile(raw_ms, 99),
                "api_p50": np.median(api_ms), "api_p99": np.percentile(api_ms, 99),
            })  # fmt: skip
    finally:
        api.terminate()
        api.wait(timeout=30)
        engine.dispose()
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lanes", type=int, default=1_000_000)
    ap.add_argument("--backends", default="sqlite,postgis")
    ap.add_argument("--postgres", default="postgresql://postgres@127.0.0.1:5432/postgres")
    ap.add_argument("--queries", type=int, default=200)
    ap.add_argument("--port", type=int, default=8790)
    args = ap.parse_args()
    table = []
    for backend in args.backends.split(","):
        url = prepare(backend, args.lanes, args.postgres)
        table += measure(backend, url, args.queries, args.port)
    print(f"\n{args.lanes} stored lanes, {args.queries} random boxes per size, pages of {PAGE}\n")
    print("| back end | box | features in the API's answer (median) | raw SQL p50 / p99 (ms) "
          "| API p50 / p99 (ms) | API / raw (p50) | API ms per 100 features |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for r in table:
        print(
            f"| {r['backend']} | {r['box']} | {r['features']:.0f} | {r['raw_p50']:.1f} / "
            f"{r['raw_p99']:.1f} | {r['api_p50']:.1f} / {r['api_p99']:.1f} | "
            f"{r['api_p50'] / r['raw_p50']:.2f} | "
            f"{100 * r['api_p50'] / max(r['features'], 1):.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
