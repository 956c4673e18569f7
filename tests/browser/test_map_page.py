"""The map view in Chromium: the lanes of the service's map drawn (what the page fetched, what
MapLibre rendered and the pixels of the canvas), the query following the view, the colours
switching, a click showing the lane's properties, and the same at phone size."""

from __future__ import annotations

import numpy as np

from tests.browser.conftest import PHONE, wait_until
from tests.browser.pixels import canvas_pixels, colour_share

LANE_COLOURS = ["#5b8fc7", "#1d3557", "#f0a202", "#c2410c", "#8d6e63", "#9b5de5"]


def published(mapped) -> list[dict]:
    box = mapped.client.http.get("/map/extent").json()["bbox"]
    r = mapped.client.http.get(
        "/map/lanes", params={"bbox": ",".join(map(str, box)), "limit": 1000}
    )
    return r.json()["features"]


def open_map(page, mapped):
    page.goto(f"{mapped.url}/ui/")
    wait_until(page, "window.lanemap.mapState.loads >= 1 && window.lanemap.map.loaded()")
    wait_until(page, "window.lanemap.mapState.idle")


def rendered_ids(page) -> list[int]:
    return page.evaluate(
        "[...new Set(window.lanemap.map.queryRenderedFeatures({layers: ['lanes']}).map(f => f.id))]"
    )


def test_the_map_draws_the_lanes_of_the_map(page, mapped):
    lanes = published(mapped)
    assert lanes, "the seeded service has no published lane"
    open_map(page, mapped)
    state = page.evaluate("window.lanemap.mapState")
    assert state["lanes"] == len(lanes) and state["error"] is None
    # The view fits the extent, so every lane is fetched and drawn.
    assert sorted(rendered_ids(page)) == sorted(f["id"] for f in lanes)
    share = colour_share(canvas_pixels(page), LANE_COLOURS)
    assert share > 0.001, f"{share:.5f} of the canvas has a lane's colour"
    assert "lanes in view" in page.inner_text("#map-status")
    assert page.locator(".maplibregl-ctrl-scale").inner_text().strip().endswith("m")


def test_the_query_follows_the_view(page, mapped):
    open_map(page, mapped)
    whole = page.evaluate("window.lanemap.mapState.bbox")
    lane = published(mapped)[0]
    lon, lat = lane["geometry"]["coordinates"][0][:2]
    zoom = page.evaluate("window.lanemap.map.getZoom()") + 3
    loads = page.evaluate("window.lanemap.mapState.loads")
    page.evaluate(f"window.lanemap.map.jumpTo({{center: [{lon}, {lat}], zoom: {zoom}}})")
    wait_until(page, f"window.lanemap.mapState.loads > {loads}")
    zoomed = page.evaluate("window.lanemap.mapState")
    west, south, east, north = zoomed["bbox"]
    assert west < lon < east and south < lat < north
    assert (east - west) < (whole[2] - whole[0]) / 6  # 8 times narrower
    assert 1 <= zoomed["lanes"] <= len(published(mapped))


def test_a_view_too_large_to_query_says_zoom_in(page, mapped):
    open_map(page, mapped)
    shown = page.evaluate("window.lanemap.mapState.lanes")
    page.evaluate("window.lanemap.map.jumpTo({zoom: 5})")  # some 20 degrees wide
    wait_until(page, "document.getElementById('map-status').textContent.includes('Zoom in')")
    assert "square degrees" in page.inner_text("#map-status")
    # The lanes already drawn stay; zooming back in queries again.
    assert page.evaluate("window.lanemap.mapState.lanes") == shown
    loads = page.evaluate("window.lanemap.mapState.loads")
    page.evaluate("window.lanemap.map.jumpTo({zoom: 18})")
    wait_until(page, f"window.lanemap.mapState.loads > {loads}")
    assert "lanes in view" in page.inner_text("#map-status")
    page.errors.clear()  # the browser logs the 400 answer itself


def tools_box(page) -> dict:
    return page.locator(".map-tools").bounding_box()


def without_box(pixels: np.ndarray, page, boxes: list[dict]) -> np.ndarray:
    """The map's pixels outside the on-screen ``boxes`` (the tools panel that floats over it)."""
    canvas = page.locator("#map canvas").bounding_box()
    scale = pixels.shape[1] / canvas["width"]
    keep = np.ones(pixels.shape[:2], bool)
    for b in boxes:
        x0, y0 = (b["x"] - canvas["x"]) * scale, (b["y"] - canvas["y"]) * scale
        x1, y1 = x0 + b["width"] * scale, y0 + b["height"] * scale
        keep[
            max(0, int(y0)) : max(0, int(np.ceil(y1))), max(0, int(x0)) : max(0, int(np.ceil(x1)))
        ] = False
    return pixels[keep][None]


def test_lanes_can_be_coloured_by_confidence(page, mapped):
    open_map(page, mapped)
    before, tools_before = canvas_pixels(page), tools_box(page)
    page.select_option("#colour-by", "confidence")
    wait_until(page, "window.lanemap.mapState.idle")  # drawn in the new colours
    after, tools_after = canvas_pixels(page), tools_box(page)
    # The panel over the map changes its size with its legend: only the map beside it counts.
    before, after = (without_box(p, page, [tools_before, tools_after]) for p in (before, after))
    # The same lines, in other colours: the category palette is (nearly) gone.
    background = colour_share(before, ["#f4f3ef"], 6)
    assert abs(colour_share(after, ["#f4f3ef"], 6) - background) < 0.2 * (1 - background)
    assert colour_share(after, LANE_COLOURS) < 0.2 * colour_share(before, LANE_COLOURS)
    assert "confidence 0.5" in page.inner_text("#legend")


def click_lane(page, lane: dict) -> None:
    """Clicks the middle vertex of ``lane`` where the map draws it."""
    lon, lat = lane["geometry"]["coordinates"][len(lane["geometry"]["coordinates"]) // 2][:2]
    xy = page.evaluate(
        f"(() => {{ const p = window.lanemap.map.project([{lon}, {lat}]); return [p.x, p.y]; }})()"
    )
    box = page.locator("#map").bounding_box()
    page.mouse.click(box["x"] + xy[0], box["y"] + xy[1])


def test_clicking_a_lane_shows_its_properties(page, mapped):
    open_map(page, mapped)
    lanes = published(mapped)
    lane = max(lanes, key=lambda f: len(f["geometry"]["coordinates"]))
    loads = page.evaluate("window.lanemap.mapState.loads")
    page.evaluate(
        "window.lanemap.map.fitBounds(" + str(bounds(lane)) + ", {padding: 200, animate: false})"
    )
    wait_until(page, f"window.lanemap.mapState.loads > {loads} && window.lanemap.mapState.idle")
    click_lane(page, lane)
    page.wait_for_selector("#lane-info:not([hidden])")
    selected = page.evaluate("window.lanemap.mapState.selected")
    shown = next(f for f in lanes if f["id"] == selected)
    text = page.inner_text("#lane-props")
    p = shown["properties"]
    assert f"{p['n_observations']} traversals, {p['n_detections']} frames" in text
    assert f"contributors\n{p['n_contributors']}" in text.replace("\t", "\n")
    assert p["last_seen"][:10] in text
    page.click("#lane-close")
    assert page.locator("#lane-info").is_hidden()


def bounds(lane: dict) -> list[list[float]]:
    c = np.array(lane["geometry"]["coordinates"])[:, :2]
    return [c.min(0).tolist(), c.max(0).tolist()]


def test_the_map_works_on_a_phone_sized_screen(phone_page, mapped):
    page = phone_page
    open_map(page, mapped)
    assert page.evaluate("window.lanemap.mapState.lanes") == len(published(mapped))
    assert page.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    canvas = page.locator("#map canvas").bounding_box()
    assert canvas["width"] == PHONE["width"] and canvas["height"] > PHONE["height"] / 2
    tools = page.locator(".map-tools").bounding_box()
    assert tools["x"] >= 0 and tools["x"] + tools["width"] <= PHONE["width"]
    assert colour_share(canvas_pixels(page), LANE_COLOURS) > 0.001
