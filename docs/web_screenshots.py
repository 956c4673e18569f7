"""Takes the README's screenshots of the web page: an embedded LaneMap (``lanemap serve``:
SQLite, in-process workers, the shipped networks) in a temporary folder, a few simulated
traversals of one street uploaded and mapped, then the page in headless Chromium at 1280x800
and at phone size. Run: python docs/web_screenshots.py  (needs Debian's chromium)"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path

from mapping_service.cli.demo import new_key, start_embedded
from mapping_service.cli.http_client import LaneMapClient
from sim.recorder import SimulationRequest, simulate

OUT = Path(__file__).parent / "screenshots"
DESKTOP, PHONE = {"width": 1280, "height": 800}, {"width": 390, "height": 844}
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def upload_street(client: LaneMapClient, tmp: Path) -> str:
    """Three traversals of benchmarks/map_quality_world.py's street (its corners give every
    segment turns to fit a focal length) by two cars; returns the last mapped segment's id."""
    req = SimulationRequest(
        tmp / "sim", "urban", 961, segments=3, vehicles=2, frames=300, start_station=400.0,
        stretch_m=300.0,
    )  # fmt: skip
    ids = []
    for i, folder in enumerate(simulate(req)):
        started = json.loads((folder / "gps_truth.json").read_text())["recorded_at"]
        r = client.upload(
            folder / "video.mp4", folder / "gps.csv", device_id=f"cam-{i % 2}",
            recorded_at=started,
        )  # fmt: skip
        r.raise_for_status()
        ids.append(r.json()["id"])
    for seg_id in ids:
        final = client.wait(seg_id, timeout_s=900)
        print(f"segment {seg_id}: {final['status']} {final.get('error') or ''}", flush=True)
    mapped = [s for s in ids if client.status(s)["status"] == "mapped"]
    return mapped[-1] if mapped else ids[-1]


def wait_until(page, expression: str, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        if time.monotonic() > end:
            raise TimeoutError(expression)
        time.sleep(0.2)


def shoot(url: str, key: str, seg_id: str) -> None:
    from playwright.sync_api import sync_playwright

    OUT.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS)
        for name, size in (("desktop", DESKTOP), ("phone", PHONE)):
            page = browser.new_context(viewport=size, is_mobile=name == "phone").new_page()
            page.goto(f"{url}/ui/")
            wait_until(page, "window.lanemap.mapState.loads >= 1 && window.lanemap.map.loaded()")
            lanes = page.evaluate("window.lanemap.mapState.lanes")
            mid = page.evaluate(
                "(() => { const c = window.lanemap.map.getCanvas(); "
                "return [c.clientWidth / 2, c.clientHeight / 2]; })()"
            )
            hits = page.evaluate(
                f"window.lanemap.map.queryRenderedFeatures([[0, {mid[1] - 200}], "
                f"[{2 * mid[0]}, {mid[1] + 200}]], {{layers: ['lanes']}}).map(f => f.id)"
            )
            if hits:  # a lane's properties open, as after a click on it
                page.evaluate(
                    "(() => { const m = window.lanemap.map; const f = m.queryRenderedFeatures("
                    "{layers: ['lanes']})[0]; const c = f.geometry.coordinates; "
                    "const p = m.project(c[Math.floor(c.length / 2)]); "
                    "m.fire('click', {point: p, lngLat: m.unproject(p)}); })()"
                )
            page.wait_for_timeout(800)
            page.screenshot(path=OUT / f"map-{name}.png")
            print(f"map ({name}): {lanes} lanes in view", flush=True)
            page.evaluate(f"localStorage.setItem('lanemap.key', {key!r})")
            page.goto(f"{url}/ui/#/segments")
            page.locator("tbody tr").first.wait_for()
            page.screenshot(path=OUT / f"segments-{name}.png")
            page.goto(f"{url}/ui/#/segments/{seg_id}")
            wait_until(page, "window.lanemap.segmentsState.calibrationPairs !== null")
            wait_until(page, "window.lanemap.segmentsState.frames > 0")
            page.wait_for_timeout(1500)
            page.set_viewport_size(
                {"width": size["width"], "height": 1500 if name == "desktop" else 2300}
            )
            page.wait_for_timeout(800)
            page.screenshot(path=OUT / f"segment-{name}.png")
        browser.close()


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        port, data = free_port(), str(Path(tmp) / "data")
        # Published from two traversals (the default is three): the street is driven three times.
        env = {
            **os.environ,
            "LANEMAP_PUBLISH_MIN_TRAVERSALS": "2",
            "LANEMAP_PUBLISH_MIN_DEVICES": "1",
        }
        key = new_key(data, "screenshots", env)
        server = start_embedded(port, data, env)
        url = f"http://127.0.0.1:{port}"
        client = LaneMapClient(url, key)
        try:
            client.wait_ready(timeout_s=120)
            seg_id = upload_street(client, Path(tmp))
            shoot(url, key, seg_id)
        finally:
            client.close()
            server.terminate()
            server.wait(timeout=60)


if __name__ == "__main__":
    main()
