"""The API fuzzed from its own OpenAPI schema (schemathesis, a bounded number of examples per
operation): no answer is a 500, and every answer's status, content type, headers and body
are what the schema says."""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from mapping_service.api.app import create_app
from mapping_service.core.settings import Settings

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]


def _document() -> dict:
    """The schema the app serves at /openapi.json (it depends on no setting)."""
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(data_dir=Path(tmp), _env_file=None)
        return create_app(settings, dispatcher=ListDispatcher()).openapi()


class ListDispatcher:
    def __init__(self):
        self.sent = []

    def send(self, task: str, segment_id: str) -> None:
        self.sent.append((task, segment_id))


schema = schemathesis.openapi.from_dict(_document())


@schema.parametrize()
@settings(
    max_examples=40, deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)  # fmt: skip
def test_every_answer_matches_the_schema_and_none_is_a_500(case, service):
    service.client.app.state.lanemap.limits.requests_per_minute = 0  # fuzz, not throttle
    case.call_and_validate(app=service.client.app, headers=service.auth(), checks=CHECKS)
