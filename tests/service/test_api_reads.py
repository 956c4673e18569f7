"""GET endpoints: a contributor's own segments only, the "not ready" answer, and the map by
bounding box: its filters, its pages, and every malformed box answered with a 400 that says
what is allowed."""

from __future__ import annotations

import json

import pytest

from mapping_service.core.settings import Settings
from mapping_service.core.tables import MapLane
from tests.service.test_api_upload import post


@pytest.fixture
def uploaded(service, simulated):
    folder = simulated.folders[0]
    r = post(service, (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes())
    return r.json()["id"]


def test_an_unknown_or_someone_elses_segment_is_not_found(service, uploaded):
    for path in ("", "/intrinsics", "/lanes"):
        assert (
            service.client.get(f"/segments/nope{path}", headers=service.auth()).status_code == 404
        )
        r = service.client.get(
            f"/segments/{uploaded}{path}", headers=service.auth(service.other_key)
        )
        assert r.status_code == 404 and r.json()["error"] == "not_found"
        assert service.client.get(f"/segments/{uploaded}{path}").status_code == 401


def test_intrinsics_before_calibration_say_not_ready_with_the_status(service, uploaded):
    r = service.client.get(f"/segments/{uploaded}/intrinsics", headers=service.auth())
    assert r.status_code == 409
    assert r.json()["status"] == "uploaded" and "not calibrated yet" in r.json()["message"]


def test_health_and_readiness(service):
    assert service.client.get("/healthz").json()["status"] == "ok"
    r = service.client.get("/readyz")
    assert r.status_code == 200 and r.json()["checks"] == {"database": "ok", "broker": "ok"}


def test_readiness_fails_when_the_broker_is_away(service, settings):
    from mapping_service.core.queue import CeleryDispatcher, make_celery

    away = Settings(**{**settings.model_dump(), "broker_url": "redis://127.0.0.1:1/0"})
    service.client.app.state.lanemap.dispatcher = CeleryDispatcher(make_celery(away))
    r = service.client.get("/readyz")
    assert r.status_code == 503 and r.json()["checks"]["broker"].startswith("unreachable")


def _lane(lon0: float, lat0: float, category=1, n_obs=1) -> MapLane:
    coords = [[lon0 + 0.0001 * i, lat0, 10.0] for i in range(5)]
    lons, lats = [c[0] for c in coords], [c[1] for c in coords]
    return MapLane(
        category=category, n_observations=n_obs, n_contributors=1, confidence=0.8, published=True,
        coordinates=json.dumps(coords), min_lon=min(lons), min_lat=min(lats),
        max_lon=max(lons), max_lat=max(lats),
    )  # fmt: skip


@pytest.fixture
def grid(service):
    """A 10 x 10 grid of short lanes 0.001 degrees apart near (5.0, 52.0), every third a
    road edge (category 20), every fourth seen twice."""
    with service.sessions() as s:
        for i in range(100):
            s.add(
                _lane(
                    5.0 + 0.001 * (i % 10),
                    52.0 + 0.001 * (i // 10),
                    20 if i % 3 == 0 else 1,
                    2 if i % 4 == 0 else 1,
                )
            )
        s.commit()


def get_map(service, **params):
    return service.client.get("/map/lanes", params=params)


def test_a_box_returns_the_lanes_inside_as_rfc7946_geojson(service, grid):
    r = get_map(service, bbox="4.9995,51.9995,5.0025,52.0015")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    fc = r.json()
    assert fc["type"] == "FeatureCollection" and "crs" not in fc
    assert len(fc["features"]) == fc["numberReturned"] == 3 * 2  # columns 0-2, rows 0-1
    f = fc["features"][0]
    assert f["geometry"]["type"] == "LineString" and len(f["geometry"]["coordinates"][0]) == 3
    lon, lat, h = f["geometry"]["coordinates"][0]
    assert 4.99 < lon < 5.01 and 51.99 < lat < 52.01 and h == 10.0
    assert set(f["properties"]) == {
        "id",
        "category",
        "n_observations",
        "n_detections",
        "n_contributors",
        "n_devices",
        "sigma_m",
        "confidence",
        "first_seen",
        "last_seen",
        "updated_at",
    }


def test_filters_by_category_and_observations(service, grid):
    box = "4.999,51.999,5.0095,52.0095"
    assert len(get_map(service, bbox=box).json()["features"]) == 100
    edges = get_map(service, bbox=box, category=20).json()["features"]
    assert len(edges) == 34 and all(f["properties"]["category"] == 20 for f in edges)
    seen_twice = get_map(service, bbox=box, min_observations=2).json()["features"]
    assert len(seen_twice) == 25


def test_pages_follow_next_links_without_overlap_or_gap(service, grid):
    ids, url, pages = [], "/map/lanes?bbox=4.999,51.999,5.0095,52.0095&limit=30", 0
    while url:
        fc = service.client.get(url).json()
        ids += [f["id"] for f in fc["features"]]
        nxt = [link["href"] for link in fc["links"] if link["rel"] == "next"]
        url, pages = (nxt[0] if nxt else None), pages + 1
    assert pages == 4 and len(ids) == 100 and len(set(ids)) == 100 and ids == sorted(ids)


@pytest.mark.parametrize(
    "bbox, words",
    [
        (None, "required"),
        ("5,52,5.1", "four"),
        ("a,b,c,d", "four numbers"),
        ("5,52,nan,53", "finite"),
        ("5.1,52,5.0,52.1", "east of max_lon"),
        ("5,52.1,5.1,52.0", "above max_lat"),
        ("5,52,185,52.1", "[-180, 180]"),
        ("5,-95,5.1,52", "[-90, 90]"),
        ("4,51,6,53", "square degrees"),
    ],
)
def test_a_bad_box_is_a_400_saying_what_is_allowed(service, bbox, words):
    r = get_map(service, **({} if bbox is None else {"bbox": bbox}))
    assert r.status_code == 400, r.text
    assert r.json()["field"] == "bbox" and words in r.json()["message"]


@pytest.mark.parametrize(
    "params", [{"limit": "0"}, {"limit": "100000"}, {"next": "abc"}, {"limit": "x"}]
)
def test_bad_paging_is_a_4xx(service, params):
    r = get_map(service, bbox="5,52,5.01,52.01", **params)
    assert r.status_code in (400, 422) and r.json()["message"]


def test_map_reads_can_require_a_key(service, grid):
    service.client.app.state.lanemap.settings = Settings(
        **{**service.settings.model_dump(), "map_requires_key": True}
    )
    assert get_map(service, bbox="5,52,5.01,52.01").status_code == 401
    r = service.client.get("/map/lanes", params={"bbox": "5,52,5.01,52.01"}, headers=service.auth())
    assert r.status_code == 200


def test_the_openapi_document_lists_every_endpoint(service):
    paths = service.client.get("/openapi.json").json()["paths"]
    seg = "/segments/{segment_id}"
    expected = {"/segments", seg, f"{seg}/intrinsics", f"{seg}/lanes", "/map/lanes", "/healthz"}
    assert expected | {"/readyz"} <= set(paths)


def test_candidates_are_counted_and_shown_to_their_owner_and_admins(service, uploaded):
    """The map may look empty because lanes wait for publication: ``/map/extent`` says how
    many wait and what the gate is, and ``include=candidates`` shows them to a key whose
    segments made them (all of them to an admin key)."""
    from mapping_service.contributors.keys import create_key
    from mapping_service.core.tables import MapLaneSource

    with service.sessions() as s:
        published, waiting = _lane(5.0, 52.0), _lane(5.0, 52.001)
        waiting.published = False
        s.add_all([published, waiting])
        s.flush()
        s.add(MapLaneSource(map_lane_id=waiting.id, segment_id=uploaded))
        admin = create_key(s, "ops", ["admin"]).key
        ids = published.id, waiting.id
        s.commit()
    extent = service.client.get("/map/extent").json()
    assert (extent["lanes"], extent["candidates"]) == (1, 1)
    assert (extent["publish_min_traversals"], extent["publish_min_devices"]) == (3, 2)
    box = {"bbox": "4.99,51.99,5.01,52.01"}

    def seen(key=None, **extra) -> list[int]:
        headers = service.auth(key) if key else {}
        r = service.client.get("/map/lanes", params={**box, **extra}, headers=headers)
        assert r.status_code == 200, r.text
        return sorted(f["id"] for f in r.json()["features"])

    assert seen() == [ids[0]]  # readers see the published lane only
    assert seen(service.key, include="candidates") == sorted(ids)  # its segment made it
    assert seen(service.other_key, include="candidates") == [ids[0]]  # not theirs
    assert seen(admin, include="candidates") == sorted(ids)
    r = service.client.get("/map/lanes", params={**box, "include": "candidates"})
    assert r.status_code == 401
