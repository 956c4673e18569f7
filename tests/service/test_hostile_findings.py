"""What a hostile user found against ``lanemap serve``: each finding reproduced as it was sent,
answered 4xx with the field at fault, and nothing left behind."""

from __future__ import annotations

import json
import logging
from concurrent.futures import ThreadPoolExecutor

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text

from mapping_service.api.app import create_app
from mapping_service.contributors.keys import create_key
from mapping_service.core.database import engine_for
from mapping_service.core.logs import NoQueryFilter
from mapping_service.core.migrations import upgrade
from mapping_service.core.queue import make_celery
from mapping_service.segments import blob_refs
from mapping_service.segments.service import ReceivedUpload, accept_upload
from mapping_service.segments.upload_checks import UploadRejectedError
from tests.backends import env_or_fallback
from tests.service.conftest import blob_files, row_count
from tests.service.postgres import drop_database, fresh_database
from tests.service.test_api_upload import post, segment  # noqa: F401 (a fixture)


def stored(service, data: bytes, holder: str):
    """``data`` put in the blob store the way an upload puts it: held before it appears."""
    return service.ctx.store.put(
        [data], hold=lambda key: blob_refs.hold(service.sessions, holder, key)
    )


def test_a_refused_upload_keeps_the_video_another_upload_holds(service, segment):  # noqa: F811
    """Two uploads of the same video at once, the second with a GPS track that is refused:
    the refusal must not delete the content-addressed video the first is about to record."""
    video, gps = segment
    st = service.client.app.state.lanemap
    a = ReceivedUpload(
        blobs={"video": stored(service, video, "a"), "gps": stored(service, gps, "a")}
    )
    bad_gps = stored(service, b"t,lat,lon\n0,1,2\n", "b")
    b = ReceivedUpload(blobs={"video": stored(service, video, "b"), "gps": bad_gps})
    with pytest.raises(UploadRejectedError):
        accept_upload(service.sessions, st.store, _contributor_id(service), b, None, "b")
    assert st.store.exists(a.blobs["video"].key)  # still there for a
    assert not st.store.exists(bad_gps.key)  # b's own track is gone
    contributor = _contributor_id(service)
    accepted = accept_upload(service.sessions, st.store, contributor, a, None, "a")
    assert not accepted.duplicate and st.store.exists(accepted.segment.video_key)
    assert row_count(service, "blob_holds") == 0  # released with the segment's row


def _contributor_id(service) -> int:
    with service.sessions() as s:
        return s.execute(text("SELECT min(id) FROM contributors")).scalar_one()


@pytest.fixture
def committed_service(tmp_path, settings):
    """The app on a database of its own whose transactions really commit (the ``service``
    fixture's single connection cannot take requests at once)."""
    admin_url = env_or_fallback("LANEMAP_TEST_DATABASE_URL", "")
    url = fresh_database(admin_url) if admin_url else f"sqlite:///{tmp_path / 'own.sqlite'}"
    upgrade(url)
    own = settings.model_copy(update={"database_url": url})
    app = create_app(own)
    with app.state.lanemap.sessions() as s:
        key = create_key(s, "racer").key
        s.commit()
    with TestClient(app, raise_server_exceptions=False) as client:
        yield client, own, key
        celery = make_celery(own)
        with celery.connection_for_write() as c:
            c.default_channel.queue_purge("calibration")
    engine_for(url).dispose()
    if admin_url:
        drop_database(admin_url, url)


def test_parallel_uploads_of_one_video_with_refused_tracks_never_fail(committed_service, segment):  # noqa: F811
    """Five uploads of the same video at once, four with a track that is refused: one 202,
    four 422, no 500, and the accepted segment's video stays readable."""
    client, own, key = committed_service
    video, gps = segment
    tracks = [gps] + [b"t,lat,lon\n0,1,2\n1,1,2\n"] * 4

    def upload(track: bytes):
        files = {"video": ("v.mp4", video, "video/mp4"), "gps": ("g.csv", track, "text/csv")}
        return client.post("/segments", files=files, headers={"Authorization": f"Bearer {key}"})

    with ThreadPoolExecutor(5) as pool:
        answers = list(pool.map(upload, tracks))
    assert sorted(r.status_code for r in answers) == [202, 422, 422, 422, 422], [
        r.text for r in answers
    ]
    store = client.app.state.lanemap.store
    with client.app.state.lanemap.sessions() as s:
        seg = s.execute(text("SELECT video_key, gps_key FROM segments")).one()
        holds = s.execute(text("SELECT count(*) FROM blob_holds")).scalar_one()
    assert store.exists(seg.video_key) and store.exists(seg.gps_key) and holds == 0
    assert len(blob_files(own)) == 2  # the refused tracks are gone, nothing is half-written


def _collection(features) -> bytes:
    return json.dumps({"type": "FeatureCollection", "features": features}).encode()


GPX_HEAD = '<?xml version="1.0"?><gpx version="1.1"><trk><trkseg>'
BAD_TRACKS = {
    "features not a list": _collection({"a": 1}),
    "geometry a string": _collection([{"type": "Feature", "geometry": "x", "properties": {}}]),
    "coordinates a string": json.dumps(
        {
            "type": "LineString",
            "coordinates": "ab",
            "properties": {"times": [0, 1]},
        }
    ).encode(),
    "ele not a number": (
        GPX_HEAD + '<trkpt lat="52" lon="5"><ele>high</ele><time>2026-05-01T08:30:00Z</time>'
        '</trkpt><trkpt lat="52.001" lon="5"><time>2026-05-01T08:30:01Z</time></trkpt>'
        "</trkseg></trk></gpx>"
    ).encode(),
    "not UTF-8": b"t,lat,lon\n\xff\xfe\n",
}


@pytest.mark.parametrize("case", sorted(BAD_TRACKS))
def test_a_malformed_track_is_refused_by_field_and_leaves_nothing(service, segment, case):  # noqa: F811
    r = post(service, segment[0], BAD_TRACKS[case])
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "gps"
    assert str(service.settings.data_dir) not in r.text  # no server path in the message
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_gpx_times_without_a_zone_are_utc_beside_an_aware_recorded_at(service, simulated):
    """Naive GPX times (UTC by the GPX schema) mixed with an aware ``recorded_at``."""
    folder = simulated.folders[0]
    lines = (folder / "gps.csv").read_text().splitlines()[1:]
    points = "".join(
        f'<trkpt lat="{row.split(",")[1]}" lon="{row.split(",")[2]}">'
        f"<time>2026-05-01T08:30:{float(row.split(',')[0]):06.3f}</time></trkpt>"
        for row in lines
    )
    gpx = (GPX_HEAD + points + "</trkseg></trk></gpx>").encode()
    video = (folder / "video.mp4").read_bytes()
    r = post(service, video, gpx, recorded_at="2026-05-01T08:30:00+00:00")
    assert r.status_code == 202, r.text


@pytest.mark.parametrize("when", ["0001-01-01T00:00:00+14:00", "9999-12-31T23:59:59-14:00"])
def test_a_recorded_at_past_the_calendar_is_refused(service, segment, when):  # noqa: F811
    r = post(service, *segment, recorded_at=when)
    assert r.status_code == 422 and r.json()["field"] == "recorded_at", r.text
    assert blob_files(service.settings) == []


@pytest.mark.parametrize("bad", ["cam\x00", "cam\n7", "cam\u202e7"])
def test_control_characters_are_refused_in_a_device_id(service, segment, bad):  # noqa: F811
    r = post(service, *segment, device_id=bad)
    assert r.status_code == 422 and r.json()["field"] == "device_id", r.text
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_control_characters_are_refused_in_a_key_name(service):
    with service.sessions() as s:
        from mapping_service.contributors.keys import create_key

        admin = create_key(s, "root", ["admin"]).key
        s.commit()
    r = service.client.post("/admin/keys", json={"name": "a\x00b"}, headers=service.auth(admin))
    assert r.status_code == 422 and r.json()["field"] == "name", r.text


@pytest.mark.parametrize(
    "query, field",
    [("next=" + "9" * 30, "next"), ("next=" + "9" * 5000, "next"),
     ("min_observations=" + "9" * 30, "min_observations")],
)  # fmt: skip
def test_query_integers_past_64_bits_are_refused(service, query, field):
    r = service.client.get(f"/map/lanes?bbox=5.10,52.08,5.12,52.09&{query}")
    assert r.status_code in (400, 422) and r.json()["field"] == field, r.text


@pytest.mark.parametrize("path, field", [("14/99999/0", "x"), ("14/0/99999", "y"), ("3/0/0", "z")])
def test_an_out_of_range_tile_names_its_coordinate(service, path, field):
    r = service.client.get(f"/map/tiles/{path}.mvt")
    assert r.status_code == 400 and r.json()["field"] == field, r.text


def _multipart(boundary: str, video: bytes, gps: bytes, tail: bytes = b"") -> bytes:
    b = boundary.encode()
    parts = [
        b"--" + b + b'\r\nContent-Disposition: form-data; name="video"; filename="v.mp4"\r\n\r\n'
        + video + b"\r\n",
        b"--" + b + b'\r\nContent-Disposition: form-data; name="gps"; filename="g.csv"\r\n\r\n'
        + gps + b"\r\n",
        b"--" + b + b"--\r\n" + tail,
    ]  # fmt: skip
    return b"".join(parts)


def test_a_boundary_longer_than_rfc_2046_allows_is_a_400(service, segment):  # noqa: F811
    boundary = "x" * 300
    r = service.client.post(
        "/segments", content=_multipart(boundary, *segment),
        headers={**service.auth(), "Content-Type": f"multipart/form-data; boundary={boundary}"},
    )  # fmt: skip
    assert r.status_code == 400 and r.json()["field"] == "body", r.text
    assert blob_files(service.settings) == []


def test_megabytes_after_the_closing_boundary_are_refused(service, segment):  # noqa: F811
    body = _multipart("b0undary", *segment, tail=b"\0" * (20 * 1024 * 1024))
    r = service.client.post(
        "/segments", content=body,
        headers={**service.auth(), "Content-Type": "multipart/form-data; boundary=b0undary"},
    )  # fmt: skip
    assert r.status_code == 422 and r.json()["field"] == "body", r.text
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_a_megabyte_of_headers_is_a_431(service):
    r = service.client.get("/healthz", headers={"X-Padding": "a" * (1024 * 1024)})
    assert r.status_code == 431 and r.json()["field"] == "headers"
    assert service.client.get("/healthz", headers={"X-Padding": "a" * 1000}).status_code == 200


def test_the_access_log_never_holds_a_query_string():
    record = logging.LogRecord(
        "uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", "/map/lanes?api_key=lm_secret&bbox=1,2,3,4", "1.1", 401), None,
    )  # fmt: skip
    assert NoQueryFilter().filter(record)
    assert "lm_secret" not in record.getMessage()
    assert record.getMessage() == '127.0.0.1:5 - "GET /map/lanes HTTP/1.1" 401'


def test_a_device_id_longer_than_its_column_is_refused_by_field(service, segment):  # noqa: F811
    r = post(service, *segment, device_id="c" * 201)
    assert r.status_code == 422 and r.json()["field"] == "device_id", r.text
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0
