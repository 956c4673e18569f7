"""API keys as an operator makes them, and inputs no one planned for: whatever the query or
the body, the API answers 4xx, never 500."""

from __future__ import annotations

import contextlib
import io

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy.orm import Session

from mapping_service.cli.main import main
from mapping_service.contributors.keys import contributor_for_key
from mapping_service.core.database import engine_for


def test_keys_create_prints_the_key_alone_on_its_last_line_and_stores_its_hash(
    tmp_path, monkeypatch
):
    monkeypatch.delenv("LANEMAP_DATABASE_URL", raising=False)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["keys", "create", "alice", "--data-dir", str(tmp_path)]) == 0
    key = out.getvalue().strip().splitlines()[-1]
    assert key.startswith("lm_") and " " not in key
    engine = engine_for(f"sqlite:///{(tmp_path / 'lanemap.sqlite').resolve()}")
    with Session(engine) as s:
        who = contributor_for_key(s, key)
        assert who is not None and who.name == "alice" and key not in who.key_sha256
        assert contributor_for_key(s, key[:-1] + ("A" if key[-1] != "A" else "B")) is None


NO_500 = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@NO_500
@given(bbox=st.text(max_size=60), limit=st.text(max_size=8), nxt=st.text(max_size=12))
def test_any_map_query_is_answered_without_a_500(service, bbox, limit, nxt):
    r = service.client.get("/map/lanes", params={"bbox": bbox, "limit": limit, "next": nxt})
    assert r.status_code < 500 and r.json()


@NO_500
@given(body=st.binary(max_size=2000), content_type=st.sampled_from(
    ["multipart/form-data; boundary=xyz", "multipart/form-data", "application/octet-stream", ""]
))  # fmt: skip
def test_any_upload_body_is_answered_without_a_500(service, body, content_type):
    headers = {**service.auth(), "Content-Type": content_type}
    r = service.client.post("/segments", content=body, headers=headers)
    assert 400 <= r.status_code < 500 and r.json()["message"]
