"""Upload throughput of ``POST /segments`` beside a raw write of the same bytes to the same
disk, and the API process's peak memory as the upload grows.

    python benchmarks/upload.py [--sizes-mb 100,1000] [--repeats 3]

Each size is a real H.264 MP4 (random noise, so that it is large) with a GPS track covering
it, made once under benchmarks/.data/upload. For each size a fresh API process (``lanemap
serve --no-workers``, embedded SQLite) takes a small upload first (opening its database and
broker connections), then the measured one over HTTP on localhost: curl sends it, and the
time runs from its first byte to the 202 answer (streaming to the blob store, hashing, the
video and GPS checks, the row). The raw write is the same bytes written in 1 MiB chunks and
fsynced, as the blob store does, into the same data folder. The peak resident memory of the
API process is read from /proc before and after the measured upload. Prints medians.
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
import numpy as np  # noqa: E402

from mapping_service.cli.http_client import LaneMapClient  # noqa: E402

DATA = Path(__file__).parent / ".data" / "upload"
LANEMAP = str(Path(sys.executable).parent / "lanemap")
FPS = 30
W, H = 1280, 720
MIB = 1024 * 1024


def make_video(path: Path, size_mb: int) -> None:
    """Noise frames until the file passes ``size_mb``; plus its GPS (gps.csv)."""
    rng = np.random.default_rng(size_mb)
    tmp = path.with_suffix(".part")
    frames, written = 0, 0
    with av.open(str(tmp), "w", format="mp4") as out:
        # Noise at a fixed quantiser: frames of a few hundred kB, like a high-bitrate dashcam's
        # (lossless noise would make each frame megabytes, slow to decode for the check).
        stream = out.add_stream("libx264", rate=FPS, options={"qp": "30", "preset": "ultrafast"})
        stream.width, stream.height, stream.pix_fmt = W, H, "yuv420p"
        stream.time_base = Fraction(1, FPS)
        while written < size_mb * 1e6 or frames < 2 * FPS:
            img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                written += packet.size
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


def curl_upload(video: Path, port: int, key: str) -> float:
    """Seconds from curl's first byte to the 202."""
    gps = video.with_name(video.stem + ".csv")
    # curl sends the body: a Python client would take a core from the server it measures.
    cmd = [
        "curl", "-sS", "-o", "/dev/null", "-w", "%{http_code} %{time_total}",
        "-H", f"Authorization: Bearer {key}", "-F", f"video=@{video};type=video/mp4",
        "-F", f"gps=@{gps};type=text/csv", f"http://127.0.0.1:{port}/segments",
    ]  # fmt: skip
    code, dt = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.split()
    assert code == "202", code
    return float(dt)


def upload_once(video: Path, warmup: Path, port: int, folder: Path) -> tuple[float, float, float]:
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
        LaneMapClient(f"http://127.0.0.1:{port}").wait_ready(60)
        curl_upload(warmup, port, key)  # the first request opens the database and broker
        before = peak_rss_mb(api.pid)
        dt = curl_upload(video, port, key)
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
    warmup = DATA / "noise-5mb.mp4"
    if not warmup.exists():
        make_video(warmup, 5)
    for size in (int(s) for s in args.sizes_mb.split(",")):
        video = DATA / f"noise-{size}mb.mp4"
        if not video.exists():
            make_video(video, size)
        nbytes = video.stat().st_size
        ups, raws, peaks = [], [], []
        for _ in range(args.repeats):
            dt, before, after = upload_once(video, warmup, args.port, DATA / "service")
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
