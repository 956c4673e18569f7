"""A 60 s, 10 fps simulator segment from upload to mapped with the shipped tiny models, on
the embedded default (``lanemap serve``: API and an in-process worker, SQLite, local blobs).

    python benchmarks/segment_pipeline.py [--seconds 60] [--fps 10] [--runs 1]
        [--positions-only]

The segment (urban preset, 480x320) is recorded once under benchmarks/.data/pipeline. The
script starts the service, uploads the segment over HTTP and follows its status every 0.1 s
until it is mapped; each task's time is what the worker logged for it, and the rest of the
wall time is spent in queues and hand-overs (including the 0.1 s polling); the decoding
within calibration and detection is what the worker logged for it ("decoded ... in N s": the
child process that decodes, from its start to the frames handed back). Prints the wall time,
each stage's share, and how far the stored lane points lie from the world's true
lines (the whole chain: detection, camera, trajectory and GPS; before any fusion).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402

from geometry.geodesy import LocalENU  # noqa: E402
from geometry.polyline import point_to_polyline_distance  # noqa: E402
from mapping_service.cli.http_client import FINAL, LaneMapClient  # noqa: E402
from sim.recorder import SimulationRequest, simulate  # noqa: E402

DATA = Path(__file__).parent / ".data" / "pipeline"
LANEMAP = str(Path(sys.executable).parent / "lanemap")
STAGES = (
    "upload (request to 202)", "calibration.fit_segment", "lanes.detect_segment",
    "map.fuse_area", "queues and hand-overs",
)  # fmt: skip
#: The stages that decode the video, each in a child process (its time is within the stage's).
DECODING = ("calibration.fit_segment", "lanes.detect_segment")


def segment(seconds: float, fps: float) -> Path:
    out = DATA / f"urban-{seconds:g}s-{fps:g}fps"
    found = sorted((out / "segments").glob("*/video.mp4")) if out.exists() else []
    if found:
        return found[0].parent
    req = SimulationRequest(out, "urban", 961, frames=int(seconds * fps), fps=fps)
    return simulate(req)[0]


def placement_m(folder: Path, lanes: dict) -> np.ndarray:
    """Horizontal distance (m) of every stored lane point to the nearest line of the world's
    ground-truth map."""
    truth = json.loads((folder.parents[1] / "map.geojson").read_text())["features"]
    o = json.loads((folder / "poses.json").read_text())["enu_origin"]
    enu = LocalENU(o["lat"], o["lon"], o["h"])

    def to_enu(coords):
        c = np.asarray(coords, dtype=float)
        return enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2])[:, :2]

    lines = [to_enu(f["geometry"]["coordinates"]) for f in truth]
    pts = np.concatenate([to_enu(f["geometry"]["coordinates"]) for f in lanes["features"]])
    return np.min([point_to_polyline_distance(pts, ln) for ln in lines], 0)


def positions_only(folder: Path) -> Path:
    """The segment's GPS without speed and course (``t,lat,lon,alt``), as many files are."""
    out = DATA / "gps-positions-only.csv"
    rows = (folder / "gps.csv").read_text().splitlines()
    out.write_text("\n".join(",".join(r.split(",")[:4]) for r in rows) + "\n")
    return out


def run_once(folder: Path, port: int, gps: Path) -> tuple[dict[str, float], np.ndarray]:
    data = DATA / "service"
    shutil.rmtree(data, ignore_errors=True)
    env = {**os.environ, "LANEMAP_DATA_DIR": str(data)}
    key = (
        subprocess.run(
            [LANEMAP, "keys", "create", "bench"],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    log = (DATA / "serve.log").open("wb")
    server = subprocess.Popen(
        [LANEMAP, "serve", "--port", str(port)], env=env, stdout=log, stderr=log
    )
    client = LaneMapClient(f"http://127.0.0.1:{port}", key)
    try:
        client.wait_ready(120)
        time.sleep(3.0)  # let the worker start consuming
        marks = {"start": time.perf_counter()}
        r = client.upload(folder / "video.mp4", gps)
        assert r.status_code == 202, r.text
        seg_id = r.json()["id"]
        marks["uploaded"] = time.perf_counter()
        while True:
            st = client.status(seg_id)
            now, status = time.perf_counter(), st["status"]
            marks.setdefault(status, now)
            if status in FINAL:
                break
            time.sleep(0.1)
        assert status == "mapped", st
        errors = placement_m(folder, client.http.get(f"/segments/{seg_id}/lanes").json())
    finally:
        client.close()
        server.terminate()
        server.wait(timeout=60)
    took, decoded = task_times((DATA / "serve.log").read_text(errors="replace"))
    total = marks["mapped"] - marks["start"]
    stages = {
        "upload (request to 202)": marks["uploaded"] - marks["start"],
        "calibration.fit_segment": took["calibration.fit_segment"],
        "lanes.detect_segment": took["lanes.detect_segment"],
        "map.fuse_area": took["map.fuse_area"],
    }
    stages["queues and hand-overs"] = total - sum(stages.values())
    for task in DECODING:  # part of its task's time, so apart from the stages' sum
        stages[f"{task}: decoding"] = decoded.get(task, float("nan"))
    return stages, errors


def task_times(log: str) -> tuple[dict[str, float], dict[str, float]]:
    """Each task's time as Celery logs it ("Task <name>[<id>] succeeded in <s>s"), and the
    seconds of its decoding: the worker's "decoded <n> frames of <w>x<h> in <s> s" lines
    (``WorkerContext.decode``, the child's whole run), which the solo worker logs before the
    line that ends the same task."""
    took: dict[str, float] = {}
    decoded: dict[str, float] = {}
    pending = None
    for line in log.splitlines():
        found = re.search(r"decoded \d+ frames of \d+x\d+ in ([\d.]+) s", line)
        if found:
            pending = (pending or 0.0) + float(found[1])
            continue
        found = re.search(
            r"Task ([\w.]+)\[[^\]]*\] (succeeded in ([\d.]+)s|raised|retry|rejected|failed)", line
        )
        if found:  # a task's end, whatever its outcome: what it decoded was its own
            if found[3]:
                took[found[1]] = float(found[3])
                if pending is not None:
                    decoded[found[1]] = pending
            pending = None
    return took, decoded


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--port", type=int, default=8792)
    ap.add_argument(
        "--positions-only", action="store_true", help="upload the GPS without speed and course"
    )
    args = ap.parse_args()
    folder = segment(args.seconds, args.fps)
    gps = positions_only(folder) if args.positions_only else folder / "gps.csv"
    results = [run_once(folder, args.port, gps) for _ in range(args.runs)]
    runs, errors = [r[0] for r in results], results[-1][1]
    med = {s: float(np.median([r[s] for r in runs])) for s in STAGES}
    total = sum(med.values())
    decoding = {t: float(np.median([r[f"{t}: decoding"] for r in runs])) for t in DECODING}
    print(f"\n{args.seconds:g} s at {args.fps:g} fps (480x320), median of {args.runs} run(s)\n")
    print("| stage | seconds | share |")
    print("|---|---|---|")
    for s in STAGES:
        print(f"| {s} | {med[s]:.1f} | {med[s] / total:.0%} |")
        if s in decoding:
            d = decoding[s]
            seconds, share = ("n/a", "") if np.isnan(d) else (f"{d:.1f}", f"{d / total:.0%}")
            print(f"| of which decoding, in its child | {seconds} | {share} |")
    print(f"| **upload to mapped** (target ≤ 180 s) | **{total:.1f}** | 100% |")
    q = np.percentile(errors, [50, 90])
    print(
        f"\nplacement: {len(errors)} stored lane points; distance to the nearest true line "
        f"median {q[0]:.2f} m, 90th percentile {q[1]:.2f} m; within 1 m: "
        f"{np.mean(errors < 1.0):.0%}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
