"""``lanemap demo``: a short simulated drive round a corner, uploaded to a running service (or
to an embedded one started for the purpose), followed with a progress bar until it is mapped;
then the camera that was fitted and the lanes that were found."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from geometry.openlane import category_name
from mapping_service.cli.http_client import FINAL, LaneMapClient

#: A town drive with a corner (enough turning for the focal fit), in no training set.
DEMO_PRESET, DEMO_SEED = "urban", 960
#: A stage's frames done of its total, and the time taken (no rate: the frames are the
#: server's, counted as it reports them, not as they pass here).
BAR = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames [{elapsed}]"


def _lanemap(*args: str, data_dir: str | None) -> list[str]:
    cmd = [sys.executable, "-m", "mapping_service.cli.main", *args]
    return cmd + ["--data-dir", data_dir] if data_dir else cmd


def new_key(data_dir: str | None, name: str = "demo", env: dict | None = None) -> str:
    """A new API key of the embedded service keeping its files in ``data_dir``."""
    cmd = _lanemap("keys", "create", name, data_dir=data_dir)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    return out.strip().splitlines()[-1]


def start_embedded(port: int, data_dir: str | None, env: dict | None = None) -> subprocess.Popen:
    """``lanemap serve`` (embedded: SQLite, in-process workers) on ``port``, output discarded."""
    cmd = _lanemap("serve", "--port", str(port), data_dir=data_dir)
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def run_demo(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.recorder import SimulationRequest, simulate

    server = None
    url = args.url or f"http://127.0.0.1:{args.port}"
    if args.url is None:
        print(f"starting an embedded LaneMap on {url}", flush=True)
        server = start_embedded(args.port, args.data_dir)
    key = args.key or os.environ.get("LANEMAP_API_KEY")
    if key is None:
        key = new_key(args.data_dir)
        print(f"made an API key for the demo (shown once): {key}", flush=True)
    client = LaneMapClient(url, key)
    try:
        try:
            alive = None if server is None else (lambda: server.poll() is None)
            client.wait_ready(timeout_s=120, alive=alive)
        except RuntimeError:
            print("lanemap demo: its embedded service stopped at once: another 'lanemap serve' "
                  "may use the same data dir (pass --data-dir DIR, or --url to use the running "
                  "one)", file=sys.stderr)  # fmt: skip
            return 1
        with tempfile.TemporaryDirectory() as tmp:
            req = SimulationRequest(Path(tmp), DEMO_PRESET, DEMO_SEED, frames=args.frames)
            folder = simulate(req)[0]
            r = client.upload(folder / "video.mp4", folder / "gps.csv", device_id="demo-cam")
        if r.status_code != 202:
            print(f"the upload was refused: {r.status_code} {r.text}", file=sys.stderr)
            return 1
        seg_id = r.json()["id"]
        print(f"uploaded segment {seg_id}")
        bars: dict[str, tqdm] = {}

        def show(st: dict) -> None:
            """One bar per stage, filled by the stage's frames done."""
            status, p = st["status"], st["progress"]
            if status in FINAL:
                return
            if status not in bars:
                for b in bars.values():
                    b.close()
                bars[status] = tqdm(
                    total=p["total"] or None, desc=f"{status:>12}", unit="frame", bar_format=BAR
                )
            bar = bars[status]
            if p["total"] and bar.total != p["total"]:
                bar.total = p["total"]
            bar.update(max(0, p["done"] - bar.n))

        final = client.wait(seg_id, on_status=show)
        for b in bars.values():
            b.close()
        if final["status"] != "mapped":
            print(f"segment {final['status']}: {final.get('error')}", file=sys.stderr)
            return 1
        cam = client.http.get(f"/segments/{seg_id}/intrinsics").json()

        def num(key: str, digits: int) -> str:  # null where the calibration saw nothing
            return "unknown" if cam[key] is None else f"{cam[key]:.{digits}f}"

        print(
            f"camera: fx {num('fx', 1)} px, principal point ({cam['cx']:.1f}, {cam['cy']:.1f}), "
            f"{cam['width']}x{cam['height']}, height {num('camera_height_m', 2)} m, pitch "
            f"{num('pitch_deg', 2)} deg ({cam['verdict']}, {cam['frames_used']} of "
            f"{cam['frames_total']} pairs used)"
        )
        lanes = client.http.get(f"/segments/{seg_id}/lanes").json()["features"]
        print(f"{len(lanes)} lane observations; the first ones:")
        for f in lanes[:5]:
            start = f["geometry"]["coordinates"][0]
            p = f["properties"]
            print(
                f"  frame {p['frame_index']:4d}  {category_name(p['category']):<22}  score "
                f"{p['confidence']:.2f}  starts at {start[1]:.6f}, {start[0]:.6f}"
            )
        if args.url is not None:  # an embedded service stops with the demo
            print(f"see it in the web page: {url}/ui/#/segments/{seg_id} (give it the key above, "
                  "or the one you passed)")  # fmt: skip
        else:
            print("the embedded service stops with the demo: to keep it and see the web page, "
                  "run 'lanemap serve' and 'lanemap demo --url http://127.0.0.1:8000'")  # fmt: skip
        return 0
    finally:
        client.close()
        if server is not None:
            server.terminate()
            server.wait(timeout=30)
