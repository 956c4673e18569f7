"""The map as OGC API - Features under ``/ogc``: the landing page and its links, conformance,
the ``lanes`` collection and its extent, its items by box and in pages (every published lane
once), one item, the errors; and GDAL's OAPIF driver (``ogrinfo``) reading a live service."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from urllib.parse import unquote

import pytest
from sqlalchemy.orm import sessionmaker

from mapping_service.core.database import make_engine
from mapping_service.core.settings import Settings
from tests.backends import missing
from tests.service.live import start_api
from tests.service.test_api_reads import _lane, grid  # noqa: F401 (a fixture)

ITEMS = "/ogc/collections/lanes/items"
CONF = "http://www.opengis.net/spec/ogcapi-features-1/1.0/conf/"
GEOJSON = "application/geo+json"
ALL = "4.999,51.999,5.0095,52.0095"  # the whole grid


def links(doc: dict) -> dict[str, dict]:
    return {link["rel"]: link for link in doc["links"]}


def test_the_landing_page_links_resolve_to_their_types(service):
    r = service.client.get("/ogc")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    rels = links(r.json())
    assert {"self", "service-desc", "service-doc", "conformance", "data"} <= set(rels)
    assert rels["self"]["href"] == "http://testserver/ogc"
    for link in rels.values():
        assert link["href"].startswith("http://testserver/"), link
        answer = service.client.get(link["href"])
        assert answer.status_code == 200, link
        if link["type"] == "application/json":
            assert answer.headers["content-type"] == "application/json" and answer.json()
    assert service.client.get(rels["service-desc"]["href"]).json()["paths"][ITEMS]


def test_conformance_lists_core_geojson_and_oas30(service):
    classes = service.client.get("/ogc/conformance").json()["conformsTo"]
    assert {CONF + c for c in ("core", "geojson", "oas30")} <= set(classes)


@pytest.mark.usefixtures("grid")
def test_the_lanes_collection_has_the_published_extent_and_its_links(service):
    doc = service.client.get("/ogc/collections").json()
    assert links(doc)["self"]["href"] == "http://testserver/ogc/collections"
    [lanes] = doc["collections"]
    assert lanes == service.client.get("/ogc/collections/lanes").json()
    assert lanes["id"] == "lanes" and lanes["itemType"] == "feature"
    assert lanes["extent"]["spatial"]["crs"] == "http://www.opengis.net/def/crs/OGC/1.3/CRS84"
    extent = service.client.get("/map/extent").json()["bbox"]
    assert lanes["extent"]["spatial"]["bbox"] == [extent]
    assert extent[0] == pytest.approx(5.0) and extent[3] == pytest.approx(52.009)
    rels = links(lanes)
    assert rels["items"] == {**rels["items"], "href": f"http://testserver{ITEMS}", "type": GEOJSON}


def test_with_no_published_lane_the_collection_has_no_extent_and_no_items(service):
    assert "extent" not in service.client.get("/ogc/collections/lanes").json()
    fc = service.client.get(ITEMS).json()
    assert fc["features"] == [] and fc["numberReturned"] == fc["numberMatched"] == 0


@pytest.mark.usefixtures("grid")
def test_items_by_box_and_limit_are_the_map_lanes_features(service):
    box = "4.9995,51.9995,5.0025,52.0015"
    r = service.client.get(ITEMS, params={"bbox": box})
    assert r.status_code == 200 and r.headers["content-type"].startswith(GEOJSON)
    fc = r.json()
    assert fc["type"] == "FeatureCollection" and fc["numberReturned"] == 6
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", fc["timeStamp"])
    assert (
        fc["features"] == service.client.get("/map/lanes", params={"bbox": box}).json()["features"]
    )
    assert all(f["id"] == f["properties"]["id"] for f in fc["features"])
    assert {"category", "n_observations", "confidence"} <= set(fc["features"][0]["properties"])
    assert unquote(links(fc)["self"]["href"]) == f"http://testserver{ITEMS}?bbox={box}"
    assert "next" not in links(fc) and "numberMatched" not in fc  # a box's count is not free
    page = service.client.get(ITEMS, params={"bbox": box, "limit": 4}).json()
    assert page["numberReturned"] == 4 and page["features"] == fc["features"][:4]
    assert links(page)["next"]["type"] == GEOJSON
    # Heights in the box (six numbers) are allowed; they select nothing more.
    three_d = service.client.get(ITEMS, params={"bbox": "4.9995,51.9995,-100,5.0025,52.0015,900"})
    assert three_d.json()["features"] == fc["features"]


@pytest.mark.usefixtures("grid")
def test_paging_by_next_links_returns_every_published_lane_once(service):
    for params in ({}, {"bbox": ALL, "limit": 30}):
        ids, url, pages, matched = [], f"http://testserver{ITEMS}", 0, set()
        while url:
            fc = service.client.get(url, params=params if pages == 0 else None).json()
            ids += [f["id"] for f in fc["features"]]
            matched.add(fc.get("numberMatched"))
            url, pages = links(fc).get("next", {}).get("href"), pages + 1
        assert len(ids) == len(set(ids)) == 100 and ids == sorted(ids)
        assert pages == (10 if not params else 4)  # the default limit is 10
        assert matched == ({100} if not params else {None})


@pytest.mark.usefixtures("grid")
def test_a_limit_above_the_page_size_gives_the_page_size_and_any_box_is_answered(service):
    service.client.app.state.lanemap.settings = Settings(
        **{**service.settings.model_dump(), "max_page_size": 30}
    )
    fc = service.client.get(ITEMS, params={"limit": 500, "bbox": "-10,40,20,60"}).json()
    assert fc["numberReturned"] == 30 and "limit=500" in links(fc)["next"]["href"]


@pytest.mark.usefixtures("grid")
def test_one_item_and_an_unknown_one(service):
    first = service.client.get(ITEMS).json()["features"][0]
    r = service.client.get(f"{ITEMS}/{first['id']}")
    assert r.status_code == 200 and r.headers["content-type"].startswith(GEOJSON)
    lane = r.json()
    assert {k: v for k, v in lane.items() if k != "links"} == first
    assert set(links(lane)) == {"self", "collection"}
    for unknown in ("999999999", "abc", "1" * 30):
        r = service.client.get(f"{ITEMS}/{unknown}")
        assert r.status_code == 404 and r.json()["error"] == "not_found", unknown
    assert service.client.get("/ogc/collections/roads/items").status_code == 404


@pytest.mark.parametrize(
    "params, field",
    [
        ({"bbox": "a,b,c,d"}, "bbox"),
        ({"bbox": "5.1,52,5.0,52.1"}, "bbox"),
        ({"bbox": "5,52,5.1"}, "bbox"),
        ({"next": "abc"}, "next"),
        ({"f": "json"}, "f"),
    ],
)
def test_bad_parameters_are_a_400_naming_the_field(service, params, field):
    r = service.client.get(ITEMS, params=params)
    assert r.status_code == 400 and r.json()["field"] == field and r.json()["message"]


@pytest.mark.usefixtures("grid")
def test_the_ogc_reads_can_require_a_key(service):
    service.client.app.state.lanemap.settings = Settings(
        **{**service.settings.model_dump(), "map_requires_key": True}
    )
    for path in ("/ogc/collections", "/ogc/collections/lanes", ITEMS):
        assert service.client.get(path).status_code == 401
        assert service.client.get(path, headers=service.auth()).status_code == 200
    assert service.client.get("/ogc").status_code == 200  # the landing page says nothing


def test_gdal_reads_the_live_service_as_an_oapif_layer(live):
    if shutil.which("ogrinfo") is None:
        missing("GDAL's ogrinfo is not installed (apt-get install gdal-bin)")
    env = live()
    env.run("migrate")
    eng = make_engine(env.database_url)
    with sessionmaker(eng)() as s:  # 25 published lanes: three of GDAL's pages of 10
        s.add_all(_lane(5.0 + 0.001 * i, 52.0, 20 if i == 7 else 1, 3 if i == 7 else 1)
                  for i in range(25))  # fmt: skip
        s.commit()
    eng.dispose()
    client = start_api(env)
    url = f"OAPIF:{client.url}/ogc"
    gdal_env = {**os.environ, "NO_PROXY": "127.0.0.1", "no_proxy": "127.0.0.1"}

    def ogrinfo(*args: str) -> str:
        done = subprocess.run(
            ["ogrinfo", "-ro", *args, url, "lanes"],
            env=gdal_env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == 0 and "ERROR" not in done.stderr, (done.stderr, env.log("api"))
        return done.stdout

    summary = ogrinfo("-al", "-so")
    assert "Layer name: lanes" in summary and "Feature Count: 25" in summary, summary
    assert "Geometry: 3D Line String" in summary, summary
    for field in ("category: Integer", "n_observations: Integer", "confidence: Real",
                  "n_contributors", "sigma_m", "updated_at"):  # fmt: skip
        assert field in summary, (field, summary)
    everything = ogrinfo("-al")
    features = everything.split("OGRFeature(lanes):")[1:]
    assert len(features) == 25, everything
    [edge] = [f for f in features if "category (Integer) = 20" in f]
    assert "n_observations (Integer) = 3" in edge and "confidence (Real) = 0.8" in edge, edge
    assert "LINESTRING Z (5.007 52.0 10," in edge, edge
    client.close()
