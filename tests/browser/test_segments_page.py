"""The segments view in Chromium, for a key holder: the key asked for and kept, the list with
status and progress (followed live while a new upload goes through the workers), and one
segment's calibration plot, camera, drawn frames and track over the lane map, at desktop
and phone size."""

from __future__ import annotations

import time

from tests.browser.conftest import PHONE, wait_until
from tests.browser.pixels import canvas_pixels, colour_share

TRACK_RED = "#e63946"


def sign_in(page, mapped, fragment: str = "#/segments") -> None:
    page.goto(f"{mapped.url}/ui/{fragment}")
    assert "Enter your API key" in page.inner_text("#segments-status")
    page.fill("#key", mapped.key)
    page.click("#key-form button[type=submit]")


def test_the_list_shows_the_keys_segments_with_status_and_progress(page, mapped):
    sign_in(page, mapped)
    row = page.locator(f"tr[data-id='{mapped.segment_id}']")
    row.wait_for()
    assert "mapped" in row.inner_text() and "web-cam" in row.inner_text()
    seg = mapped.client.status(mapped.segment_id)
    bar = row.locator("progress")
    assert float(bar.get_attribute("value")) == seg["progress"]["done"] > 0
    assert float(bar.get_attribute("max")) == seg["progress"]["total"]
    # The key stays in this browser: a reload shows the list without asking again.
    page.reload()
    page.locator(f"tr[data-id='{mapped.segment_id}']").wait_for()
    page.click("#key-forget")
    assert page.locator("#segment-list").is_hidden()
    assert page.evaluate("localStorage.getItem('lanemap.key')") is None


def test_a_wrong_key_is_told_not_a_blank_page(page, mapped):
    page.goto(f"{mapped.url}/ui/#/segments")
    page.fill("#key", "lm_not-a-key")
    page.click("#key-form button[type=submit]")
    wait_until(page, "document.getElementById('segments-status').textContent.includes('unknown')")
    assert page.locator("#segment-list").is_hidden()
    page.errors.clear()  # the browser logs the 401 answer itself


def test_the_list_follows_a_new_upload_live(page, mapped, simulated):
    sign_in(page, mapped)
    page.locator(f"tr[data-id='{mapped.segment_id}']").wait_for()
    folder = simulated.folders[0]
    r = mapped.client.upload(folder / "video.mp4", folder / "gps.csv", device_id="live-cam")
    seg_id = r.json()["id"]
    seen, end = [], time.monotonic() + 300
    while time.monotonic() < end:
        cell = page.locator(f"tr[data-id='{seg_id}'] .badge")
        status = cell.inner_text() if cell.count() else None
        if status and (not seen or seen[-1] != status):
            seen.append(status)
        if status in ("mapped", "failed", "insufficient rotation"):
            break
        time.sleep(0.2)
    final = mapped.client.status(seg_id)["status"]
    assert seen[-1] == final.replace("_", " "), seen
    assert len(seen) >= 2, f"the page showed only {seen}: it did not follow the segment"


def open_detail(page, mapped) -> dict:
    sign_in(page, mapped, f"#/segments/{mapped.segment_id}")
    wait_until(page, "window.lanemap.segmentsState.calibrationPairs !== null", 60)
    wait_until(page, "window.lanemap.segmentsState.frames > 0 && "
                     "window.lanemap.segmentsState.track > 0", 60)  # fmt: skip
    return mapped.client.http.get(f"/segments/{mapped.segment_id}/calibration").json()


def test_a_segment_shows_its_calibration_plot_camera_frames_and_track(page, mapped):
    pic = open_detail(page, mapped)
    chart = page.locator("#calibration-chart svg")
    inside = [
        p for p in pic["pairs"]
        if p["f_hat"] is not None and abs(p["rz"]) <= pic["rz_span"]
    ]  # fmt: skip
    drawn = int(chart.get_attribute("data-pairs-drawn"))
    assert 0 < drawn <= len(inside)
    assert chart.locator("circle.used").count() == sum(p["used"] for p in inside) > 0
    assert chart.locator("polygon.band").count() == 2 and chart.locator("line.fit").count() == 1
    assert f"f = {pic['fx']:.1f} px" in chart.text_content()
    camera = page.inner_text("#camera-props")
    assert f"{pic['camera_height_m']:.2f} m" in camera and f"{pic['pitch_deg']:.2f}°" in camera
    frames = mapped.client.http.get(f"/segments/{mapped.segment_id}/frames").json()
    images = page.locator("#frames img")
    assert images.count() == len(frames) > 0
    widths = page.evaluate("[...document.querySelectorAll('#frames img')].map(i => i.naturalWidth)")
    assert all(w > 0 for w in widths)
    track = page.locator("#track-map")
    track.scroll_into_view_if_needed()
    wait_until(page, "window.lanemap.segmentsState.trackDrawn")
    # Over the lane map round it: the segment's own published lanes are there.
    wait_until(page, "window.lanemap.segmentsState.trackLanes > 0")
    assert colour_share(canvas_pixels(page, "#track-map canvas"), [TRACK_RED]) > 0.002


def test_a_segment_on_a_phone_sized_screen(phone_page, mapped):
    page = phone_page
    open_detail(page, mapped)
    assert page.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    chart = page.locator("#calibration-chart svg").bounding_box()
    track = page.locator("#track-map").bounding_box()
    assert (
        chart["width"] > 0.8 * PHONE["width"] - 60 and chart["x"] + chart["width"] <= PHONE["width"]
    )
    assert track["y"] > chart["y"] + chart["height"]  # the cards stack
