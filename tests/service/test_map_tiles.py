"""Vector tiles of the published map: a tile over known lanes decodes (Mapbox Vector Tile 2)
and holds exactly the published lanes that cross it, in tile coordinates where they are;
tiles outside the zoom range or the world are refused with a reason."""

from __future__ import annotations

import json

import mapbox_vector_tile
import numpy as np

from geometry.web_mercator import lonlat_from_mercator, mercator_from_lonlat, tile_bounds, tile_of
from mapping_service.core.tables import MapLane

Z = 17


def _lane(lon0: float, lat0: float, published: bool = True) -> MapLane:
    coords = [[lon0 + 0.00005 * i, lat0, 10.0] for i in range(5)]
    return MapLane(
        category=1, n_observations=4, n_contributors=2, n_devices=2, confidence=0.8,
        published=published, coordinates=json.dumps(coords), min_lon=lon0, min_lat=lat0,
        max_lon=lon0 + 0.0002, max_lat=lat0,
    )  # fmt: skip


def test_a_tile_over_known_lanes_holds_them(service):
    x, y = tile_of(5.0, 52.0, Z)
    bounds = tile_bounds(Z, x, y)
    lon, lat = lonlat_from_mercator(
        np.array([(bounds[0] + bounds[2]) / 2, (bounds[1] + bounds[3]) / 2])
    )
    places = [(lon, lat, True), (lon, lat + 0.0002, True), (lon, lat + 0.0001, False),
              (lon + 0.01, lat + 0.01, True)]  # fmt: skip
    lanes = {}
    with service.sessions() as s:
        for k, (a, b, pub) in enumerate(places):
            lane = _lane(a, b, pub)
            s.add(lane)
            s.flush()
            lanes[k] = lane.id
        s.commit()
    r = service.client.get(f"/map/tiles/{Z}/{x}/{y}.mvt")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/vnd.mapbox-vector-tile"
    layer = mapbox_vector_tile.decode(r.content)["lanes"]
    assert layer["extent"] == 4096
    found = {f["properties"]["id"]: f for f in layer["features"]}
    assert all(f["id"] == f["properties"]["id"] for f in layer["features"])  # the feature id too
    assert set(found) == {lanes[0], lanes[1]}  # the candidate and the far lane are not in it
    f = found[lanes[0]]
    assert f["properties"]["n_observations"] == 4 and f["properties"]["category"] == 1
    assert f["geometry"]["type"] == "LineString"
    # Where the lane is: its first vertex in tile units (y up, as the decoder gives them).
    start = mercator_from_lonlat(np.array([lon]), np.array([lat]))[0]
    expect = (start - bounds[:2]) / (bounds[2] - bounds[0]) * 4096
    got = np.asarray(f["geometry"]["coordinates"][0], dtype=float)
    assert np.abs(got - expect).max() <= 1.0


def test_an_empty_tile_is_no_content_and_bad_tiles_are_refused(service):
    assert service.client.get("/map/tiles/16/0/0.mvt").status_code == 204
    r = service.client.get("/map/tiles/10/500/300.mvt")
    assert r.status_code == 400 and "zoom 14" in r.json()["message"]
    r = service.client.get(f"/map/tiles/{Z}/{2**Z}/0.mvt")
    assert r.status_code == 400 and "x and y" in r.json()["message"]
    assert service.client.get("/map/tiles/16/a/0.mvt").status_code == 422
