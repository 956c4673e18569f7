"""POST /segments: what is accepted, what is refused (each with a 4xx that says what to fix),
and that a refused upload leaves no blob and no row behind."""

from __future__ import annotations

import pytest

from mapping_service.core.settings import Settings
from tests.service.conftest import blob_files, row_count


def post(service, video: bytes, gps: bytes, key=None, headers=None, **fields):
    files = {"video": ("video.mp4", video, "video/mp4"), "gps": ("gps.csv", gps, "text/csv")}
    h = {**service.auth(key), **(headers or {})}
    return service.client.post("/segments", files=files, data=fields, headers=h)


@pytest.fixture
def segment(simulated):
    folder = simulated.folders[0]
    return (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes()


def test_an_upload_is_accepted_stored_and_queued_for_calibration(service, segment):
    r = post(service, *segment, device_id="cam-1", recorded_at="2026-05-01T08:30:00Z")
    assert r.status_code == 202, r.text
    body = r.json()
    assert body["status"] == "uploaded" and not body["duplicate"]
    assert r.headers["location"] == body["status_url"] == f"/segments/{body['id']}"
    assert service.queued("calibration") == [("calibration.fit_segment", [body["id"]])]
    st = service.client.get(body["status_url"], headers=service.auth()).json()
    assert (st["frames"], st["fps"], st["width"], st["height"]) == (24, 10.0, 480, 320)
    assert st["device_id"] == "cam-1" and st["recorded_at"].startswith("2026-05-01T08:30:00")
    assert st["status"] == "uploaded" and st["duration_s"] == pytest.approx(2.4)
    assert len(blob_files(service.settings)) == 2  # the video and the GPS, nothing else


def test_the_same_upload_twice_is_one_segment(service, segment):
    a = post(service, *segment).json()
    b = post(service, *segment).json()
    assert b["id"] == a["id"] and b["duplicate"]
    assert row_count(service, "segments") == 1
    assert len(service.queued("calibration")) == 1


def test_an_idempotency_key_returns_its_segment_and_refuses_other_content(
    service, segment, simulated
):
    other = (simulated.folders[1] / "video.mp4").read_bytes(), segment[1]
    first = post(service, *segment, headers={"Idempotency-Key": "k-1"}).json()
    again = post(service, *segment, headers={"Idempotency-Key": "k-1"}).json()
    assert again["id"] == first["id"] and again["duplicate"]
    before = blob_files(service.settings)
    r = post(service, *other, headers={"Idempotency-Key": "k-1"})
    assert r.status_code == 422 and r.json()["field"] == "Idempotency-Key"
    assert blob_files(service.settings) == before and row_count(service, "segments") == 1


@pytest.mark.parametrize("key", [None, "lm_nothere_secret", "not-a-key"])
def test_uploading_needs_a_valid_key(service, segment, key):
    headers = {} if key is None else {"X-API-Key": key}
    files = {"video": ("v.mp4", segment[0]), "gps": ("g.csv", segment[1])}
    r = service.client.post("/segments", files=files, headers=headers)
    assert r.status_code == 401 and "API key" in r.json()["message"]
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_the_x_api_key_header_is_accepted(service, segment):
    files = {"video": ("v.mp4", segment[0]), "gps": ("g.csv", segment[1])}
    r = service.client.post("/segments", files=files, headers={"X-API-Key": service.key})
    assert r.status_code == 202, r.text


def _gps(rows: list[str]) -> bytes:
    return ("t,lat,lon\n" + "\n".join(rows) + "\n").encode()


def _shifted_gps(segment, seconds: float) -> bytes:
    lines = segment[1].decode().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        t, rest = line.split(",", 1)
        out.append(f"{float(t) + seconds},{rest}")
    return ("\n".join(out) + "\n").encode()


BAD = {
    "empty video": (lambda s: (b"", s[1]), "video"),
    "text as video": (lambda s: (b"t,lat,lon\n0,52,5\n" * 100, s[1]), "video"),
    "truncated video": (lambda s: (s[0][: len(s[0]) // 3], s[1]), "video"),
    "GPS with NaN": (lambda s: (s[0], _gps(["0,52.0,5.0", "1,nan,5.0", "2,52.0,5.0"])), "gps"),
    "latitude out of range": (lambda s: (s[0], _gps(["0,52,5", "1,95,5", "2,52,5"])), "gps"),
    "unsorted fixes": (lambda s: (s[0], _gps(["0,52,5", "2,52,5.0001", "1,52,5.0002"])), "gps"),
    "GPS beside the video": (lambda s: (s[0], _shifted_gps(s, 100.0)), "gps"),
    "binary GPS": (lambda s: (s[0], bytes(range(256)) * 4), "gps"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_upload_is_refused_naming_its_field_and_leaves_nothing(service, segment, case):
    make, field = BAD[case]
    r = post(service, *make(segment))
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == field and body["message"].startswith(f"{field}: ")
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0
    assert service.queued("calibration") == []


def test_a_refused_upload_keeps_a_blob_an_accepted_segment_shares(service, segment):
    assert post(service, *segment).status_code == 202
    before = blob_files(service.settings)
    r = post(service, segment[0], _gps(["0,52,5", "1,nan,5"]))
    assert r.status_code == 422 and blob_files(service.settings) == before


@pytest.mark.parametrize("missing", ["video", "gps"])
def test_a_missing_part_is_named(service, segment, missing):
    files = {"video": ("v.mp4", segment[0]), "gps": ("g.csv", segment[1])}
    del files[missing]
    r = service.client.post("/segments", files=files, headers=service.auth())
    assert r.status_code == 422 and r.json()["field"] == missing
    assert blob_files(service.settings) == []


def test_a_bad_recorded_at_and_an_unknown_field_are_named(service, segment):
    r = post(service, *segment, recorded_at="yesterday")
    assert r.status_code == 422 and r.json()["field"] == "recorded_at"
    r = post(service, *segment, colour="blue")
    assert r.status_code == 422 and r.json()["field"] == "colour"
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0


def test_a_body_that_is_not_multipart_is_refused(service):
    r = service.client.post(
        "/segments", content=b"{}", headers={**service.auth(), "Content-Type": "application/json"}
    )
    assert r.status_code == 422 and "multipart/form-data" in r.json()["message"]


def test_an_upload_over_the_limit_gets_413_and_leaves_nothing(service, segment, engine):
    small = Settings(**{**service.settings.model_dump(), "max_video_bytes": len(segment[0]) - 1})
    service.client.app.state.lanemap.settings = small
    r = post(service, *segment)
    assert r.status_code == 413 and "limit" in r.json()["message"]
    assert blob_files(service.settings) == [] and row_count(service, "segments") == 0
