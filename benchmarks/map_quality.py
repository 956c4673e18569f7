"""How good the fused map gets as traversals are added: 20 traversals of one street by 5
vehicles (each with its own unknown dashcam and GPS receiver, both directions), pushed one by
one through the real embedded service (``lanemap serve``: upload, calibration with the shipped
networks, lane detection with the shipped tiny detector, fusion), and the map scored against
the world's true lines after 1, 2, 5, 10 and 20 of them (``benchmarks/map_scoring.py``).

    python benchmarks/map_quality.py [--json] [--plot PATH] [--port 8793]

So that one traversal has a map to score, the service runs with the publication gate at one
traversal from one device; the last row scores the 20-traversal map as published with the
default gate (3 traversals from 2 devices). The recording (about 25 minutes on two cores) is
kept under benchmarks/.data/map_quality; the service's run takes about as long again.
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
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks.* beside this file

import numpy as np  # noqa: E402

from benchmarks.map_quality_plot import draw_curves  # noqa: E402
from benchmarks.map_quality_world import DATA, REQUEST, traversals  # noqa: E402
from benchmarks.map_scoring import Stretch, score  # noqa: E402
from geometry.geodesy import LocalENU  # noqa: E402
from mapping_service.cli.http_client import LaneMapClient  # noqa: E402

LANEMAP = str(Path(sys.executable).parent / "lanemap")
CHECKPOINTS = (1, 2, 5, 10, 20)
KEYS = ("traversals", "ap_0_5", "ap_1_0", "ap_1_5", "lateral_p50_m", "lateral_p90_m")


def world_truth(folder: Path):
    """The true lines (ENU, 2D), the scored stretch, the ENU frame and the query box."""
    truth = json.loads((REQUEST.out / "map.geojson").read_text())["features"]
    o = json.loads((folder / "poses.json").read_text())["enu_origin"]
    enu = LocalENU(o["lat"], o["lon"], o["h"])
    lines, centre = [], None
    for f in truth:
        c = np.asarray(f["geometry"]["coordinates"], dtype=float)
        xy = enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2])[:, :2]
        lines.append(xy)
        if f["properties"]["offset_m"] == 0.0:
            centre = xy
    s0 = REQUEST.start_station
    stretch = Stretch(centre, s0, s0 + REQUEST.stretch_m)
    near = np.concatenate(lines)
    geo = enu.geodetic_from_enu(np.column_stack([near, np.zeros(len(near))]))
    box = (geo[:, 1].min(), geo[:, 0].min(), geo[:, 1].max(), geo[:, 0].max())
    return lines, stretch, enu, box


def fetch_map(client: LaneMapClient, box) -> list[dict]:
    features, params = [], {"bbox": ",".join(f"{v:.6f}" for v in box), "limit": 1000}
    url = "/map/lanes"
    while url:
        page = client.http.get(url, params=params).json()
        features += page["features"]
        nxt = [ln["href"] for ln in page.get("links", []) if ln.get("rel") == "next"]
        url, params = (nxt[0], None) if nxt else (None, None)
    return features


def score_features(features, truth, stretch, enu) -> dict:
    pred, conf = [], []
    for f in features:
        c = np.asarray(f["geometry"]["coordinates"], dtype=float)
        pred.append(enu.enu_from_geodetic(c[:, 1], c[:, 0], c[:, 2])[:, :2])
        conf.append(f["properties"]["confidence"])
    return score(truth, pred, conf, stretch)


def start_service(data: Path, port: int):
    shutil.rmtree(data, ignore_errors=True)
    env = {
        **os.environ,
        "LANEMAP_DATA_DIR": str(data),
        "LANEMAP_PUBLISH_MIN_TRAVERSALS": "1",
        "LANEMAP_PUBLISH_MIN_DEVICES": "1",
    }
    out = subprocess.run(
        [LANEMAP, "keys", "create", "bench"], env=env, capture_output=True, text=True, check=True
    )
    log = (data.parent / "serve.log").open("wb")
    server = subprocess.Popen([LANEMAP, "serve", "--port", str(port)], env=env, stdout=log,
                              stderr=log)  # fmt: skip
    return server, out.stdout.strip().splitlines()[-1]


def fusion_seconds(log: Path) -> list[float]:
    text = log.read_text(errors="replace")
    return [float(x) for x in re.findall(r"Task map\.fuse_area\[.*\] succeeded in ([\d.]+)s", text)]


def run(port: int) -> tuple[list[dict], list[float]]:
    folders = traversals()
    truth, stretch, enu, box = world_truth(folders[0])
    server, key = start_service(DATA / "service", port)
    client = LaneMapClient(f"http://127.0.0.1:{port}", key)
    rows = []
    try:
        client.wait_ready(120)
        for n, folder in enumerate(folders, 1):
            cal = json.loads((folder / "calibration.json").read_text())
            started = json.loads((folder / "gps_truth.json").read_text())["recorded_at"]
            r = client.upload(folder / "video.mp4", folder / "gps.csv",
                              device_id=cal["device_id"], recorded_at=started)  # fmt: skip
            assert r.status_code == 202, r.text
            final = client.wait(r.json()["id"], timeout_s=1800)
            print(f"traversal {n}: {folder.name} {final['status']}", file=sys.stderr)
            if n in CHECKPOINTS:
                features = fetch_map(client, box)
                rows.append({"traversals": n, **score_features(features, truth, stretch, enu)})
                print(f"  {rows[-1]}", file=sys.stderr)
                if n == CHECKPOINTS[-1]:
                    gated = [f for f in features if f["properties"]["n_observations"] >= 3
                             and f["properties"]["n_devices"] >= 2]  # fmt: skip
                    rows.append({"traversals": f"{n} (default gate)",
                                 **score_features(gated, truth, stretch, enu)})  # fmt: skip
    finally:
        client.close()
        server.terminate()
        server.wait(timeout=60)
    return rows, fusion_seconds(DATA / "serve.log")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON list instead")
    ap.add_argument("--plot", type=Path, default=DATA / "map_quality.png")
    ap.add_argument("--port", type=int, default=8793)
    args = ap.parse_args()
    started = time.perf_counter()
    rows, fusion_s = run(args.port)
    draw_curves([r for r in rows if isinstance(r["traversals"], int)], args.plot)
    if args.json:
        curve = [r for r in rows if isinstance(r["traversals"], int)]  # the gate row is extra
        print(json.dumps([{k: r[k] for k in KEYS} for r in curve]))
        return 0
    print(f"\n{REQUEST.segments} traversals by {REQUEST.vehicles} vehicles, urban street "
          f"{REQUEST.stretch_m:g} m, scored against the world's true lines\n")  # fmt: skip
    print("| traversals | AP@0.5 | AP@1.0 | AP@1.5 | lateral p50 | p90 | complete 0.2/0.5/1.0 m "
          "| correct 0.2/0.5/1.0 m | map km |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        comp = "/".join(f"{r[f'completeness_{b}']:.2f}" for b in ("0_2", "0_5", "1_0"))
        corr = "/".join(f"{r[f'correctness_{b}']:.2f}" for b in ("0_2", "0_5", "1_0"))
        print(f"| {r['traversals']} | {r['ap_0_5']:.2f} | {r['ap_1_0']:.2f} | {r['ap_1_5']:.2f} "
              f"| {r['lateral_p50_m']:.2f} m | {r['lateral_p90_m']:.2f} m | {comp} | {corr} "
              f"| {r['map_km']:.2f} |")  # fmt: skip
    if fusion_s:
        print(
            f"\nmap.fuse_area: {fusion_s[0]:.1f} s with 1 traversal, median "
            f"{np.median(fusion_s):.1f} s, {fusion_s[-1]:.1f} s with {len(fusion_s)}"
        )
    print(f"plot: {args.plot}; wall time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
