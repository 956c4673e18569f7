"""Upload throughput of ``POST /segments`` beside a raw write of the same bytes to the same
disk, and the API process's peak memory as the upload grows.

    python benchmarks/upload.py [--sizes-mb 100,1000] [--repeats 3]

Each size is a real H.264 MP4 (lossless random noise, so that the file is large) with a GPS
track covering it, made once under benchmarks/.data/upload. For each size a fresh API process
(``lanemap serve --no-workers``, embedded SQLite) takes the upload over HTTP on localhost;
the time runs from the first byte sent to the 202 answer (streaming to the blob store,
hashing, the video and GPS checks, the row). The raw write is the same bytes written in 1 MiB
chunks and fsynced, as the blob store does, into the same data folder. The peak resident
memory of the API process is read from /proc before and after. Prints medians.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import av  # noqa: E402
import httpx  # noqa: E402
import numpy as np  # noqa: E402

DATA = Path(__file__).parent / ".data" / "upload"
LANEMAP = str(Path(sys.executable).parent / "lanemap")
FPS = 30
W, H = 1280, 720
MIB = 1024 * 1024


def make_video(path: Path, size_mb: int) -> None:
    """Lossless noise frames until the file passes ``size_mb``; plus its GPS (gps.csv)."""
    rng = np.random.default_rng(size_mb)
    tmp = path.with_suffix(".part")
    frames = 0
    with av.open(str(tmp), "w", format="mp4") as out:
        stream = out.add_stream("libx264", rate=FPS, options={"qp": "0", "preset": "ultrafast"})
        stream.width, stream.height, stream.pix_fmt = W, H, "yuv420p"
        stream.time_base = Fraction(1, FPS)
        while tmp.stat().st_size < size_mb * 1e6 or frames < 2 * FPS:
            img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(packet)
            frames += 1
        for packet in stream.encode():
            out.mux(packet)
    tmp.rename(path)
    t = np.arange(0.0, frames / FPS + 1.0, 0.2)
    rows = [f"{x:.3f},{52.0 + 1e-5 * x:.8f},{5.0:.8f}" for x in t]
    path.with_name(path.stem + ".csv").write_text("t,lat,lon\n" + "\n".join(rows) + "\n")


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM")


def raw_write_s(src: Path, folder: Path) -> float:
    dst = folder / "raw-write.bin"
    t = time.perf_counter()
    with src.open("rb") as f, dst.open("wb") as out:
        while chunk := f.read(MIB):
            out.write(chunk)
        out.flush()
        os.fsync(out.fileno())
    dt = time.perf_counter() - t
    dst.unlink()
    return dt


def upload_once(video: Path, port: int, folder: Path) -> tuple[float, float, float]:
    """(seconds to the 202, peak RSS MiB at start, peak RSS MiB after) on a fresh API."""
    shutil.rmtree(folder, ignore_errors=True)
    env = {**os.environ, "LANEMAP_DATA_DIR": str(folder), "LANEMAP_MAX_VIDEO_BYTES": str(4 << 30)}
    out = subprocess.run(
        [LANEMAP, "keys", "create", "bench"], env=env, capture_output=True, text=True
    )
    key = out.stdout.strip().splitlines()[-1]
    cmd = [LANEMAP, "serve", "--no-workers", "--port", str(port)]
    api = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600)
        for _ in range(300):
            try:
                if client.get("/healthz").status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        before = peak_rss_mb(api.pid)
        gps = video.with_name(video.stem + ".csv")
        with video.open("rb") as v, gps.open("rb") as g:
            files = {"video": ("video.mp4", v, "video/mp4"), "gps": ("gps.csv", g, "text/csv")}
            t = time.perf_counter()
            r = client.post("/segments", files=files, headers={"Authorization": f"Bearer {key}"})
            dt = time.perf_counter() - t
        assert r.status_code == 202, r.text
        return dt, before, peak_rss_mb(api.pid)
    finally:
        api.terminate()
        api.wait(timeout=30)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes-mb", default="100,1000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--port", type=int, default=8791)
    args = ap.parse_args()
    DATA.mkdir(parents=True, exist_ok=True)
    rows = []
    for size in (int(s) for s in args.sizes_mb.split(",")):
        video = DATA / f"noise-{size}mb.mp4"
        if not video.exists():
            make_video(video, size)
        nbytes = video.stat().st_size
        ups, raws, peaks = [], [], []
        for _ in range(args.repeats):
            dt, before, after = upload_once(video, args.port, DATA / "service")
            ups.append(dt)
            raws.append(raw_write_s(video, DATA))
            peaks.append((before, after))
        up, raw = float(np.median(ups)), float(np.median(raws))
        rows.append(
            (nbytes / 1e6, nbytes / MIB / up, nbytes / MIB / raw, raw / up, *np.median(peaks, 0))
        )
    shutil.rmtree(DATA / "service", ignore_errors=True)
    print(f"\nmedians of {args.repeats} runs; API and client on the same 2-core machine\n")
    print(
        "| upload (MB) | API (MiB/s) | raw write (MiB/s) | API / raw "
        "| API peak RSS before / after (MiB) |"
    )
    print("|---|---|---|---|---|")
    for mb, api, raw, ratio, before, after in rows:
        print(f"| {mb:.0f} | {api:.0f} | {raw:.0f} | {ratio:.0%} | {before:.0f} / {after:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
