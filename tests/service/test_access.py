"""Who may do what: key scopes, revocation that holds from the next request, per-key request
rates and daily upload quotas (429 with Retry-After), and raw uploads served to their owner
and operators only."""

from __future__ import annotations

import pytest

from mapping_service.contributors.keys import create_key
from tests.service.conftest import blob_files, row_count
from tests.service.test_api_upload import post


def _key(service, *scopes: str) -> str:
    with service.sessions() as s:
        key = create_key(s, "scoped", scopes).key
        s.commit()
    return key


@pytest.fixture
def segment(simulated):
    folder = simulated.folders[0]
    return (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes()


def test_a_key_does_only_what_its_scopes_allow(service, segment):
    reader = _key(service, "read")
    r = post(service, *segment, key=reader)
    assert r.status_code == 403 and "upload" in r.json()["message"]
    assert row_count(service, "segments") == 0 and blob_files(service.settings) == []
    service.settings.map_requires_key = True
    box = {"bbox": "5.0,52.0,5.1,52.1"}
    assert service.client.get("/map/lanes", params=box, headers=service.auth(reader)).is_success
    uploader = _key(service, "upload")
    assert (
        service.client.get("/map/lanes", params=box, headers=service.auth(uploader)).status_code
        == 403
    )
    r = service.client.post("/admin/keys", json={"name": "x"}, headers=service.auth(uploader))
    assert r.status_code == 403


def test_an_admin_makes_keys_and_a_revoked_key_is_refused_at_once(service, segment):
    admin = _key(service, "admin")
    r = service.client.post(
        "/admin/keys", json={"name": "fleet", "scopes": ["upload"]}, headers=service.auth(admin)
    )
    assert r.status_code == 201, r.text
    new = r.json()
    assert new["scopes"] == ["upload"] and new["key"].startswith("lm_")
    assert post(service, *segment, key=new["key"]).status_code == 202
    gone = service.client.delete(
        f"/admin/keys/{new['contributor_id']}", headers=service.auth(admin)
    )
    assert gone.status_code == 204
    r = service.client.get("/segments/x", headers=service.auth(new["key"]))
    assert r.status_code == 401 and "revoked" in r.json()["message"]
    missing = service.client.delete("/admin/keys/999999", headers=service.auth(admin))
    assert missing.status_code == 404
    bad = service.client.post(
        "/admin/keys", json={"name": "x", "scopes": ["root"]}, headers=service.auth(admin)
    )
    assert bad.status_code == 422


def test_raw_uploads_go_to_their_owner_and_admins_only(service, segment):
    seg_id = post(service, *segment).json()["id"]
    own = service.client.get(f"/segments/{seg_id}/video", headers=service.auth())
    assert own.status_code == 200 and own.content == segment[0]
    gps = service.client.get(f"/segments/{seg_id}/gps", headers=service.auth())
    assert gps.content == segment[1]
    for path in ("video", "gps", "lanes", ""):
        url = f"/segments/{seg_id}/{path}".rstrip("/")
        r = service.client.get(url, headers=service.auth(service.other_key))
        assert r.status_code == 404, url  # not even whether it exists
        assert service.client.get(url).status_code == 401
    admin = _key(service, "admin")
    r = service.client.get(f"/segments/{seg_id}/video", headers=service.auth(admin))
    assert r.status_code == 200 and r.content == segment[0]


def test_a_key_past_its_request_rate_is_told_when_to_come_back(service):
    service.client.app.state.lanemap.limits.requests_per_minute = 3
    answers = [service.client.get("/segments/nothing", headers=service.auth()) for _ in range(5)]
    assert [r.status_code for r in answers] == [404, 404, 404, 429, 429]
    assert 1 <= int(answers[-1].headers["retry-after"]) <= 60
    assert answers[-1].json()["error"] == "too_many_requests"
    # Another key has its own allowance.
    other = service.client.get("/segments/nothing", headers=service.auth(service.other_key))
    assert other.status_code == 404


def test_a_spent_daily_quota_refuses_uploads_and_keeps_nothing(service, segment):
    limits = service.client.app.state.lanemap.limits
    limits.daily_upload_bytes = len(segment[0]) + len(segment[1]) + 5000  # about one upload
    assert post(service, *segment).status_code == 202
    again = post(service, segment[0][:-10], segment[1])
    assert again.status_code == 429, again.text
    assert 1 <= int(again.headers["retry-after"]) <= 86_400 and "quota" in again.json()["message"]
    assert row_count(service, "segments") == 1 and len(blob_files(service.settings)) == 2
