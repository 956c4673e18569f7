"""What an operator sees: Prometheus metrics at /metrics (request latencies by route,
segments by status, queue depths) and from the workers (stage durations, failures), and JSON
log lines that carry the segment's id on every line of its processing."""

from __future__ import annotations

import json
import logging

from prometheus_client import REGISTRY
from prometheus_client.parser import text_string_to_metric_families

from mapping_service.core.logs import JsonFormatter, SegmentFilter
from mapping_service.workers.calibration_stage import run_calibration
from mapping_service.workers.stages import SegmentFailedError
from mapping_service.workers.tasks import run_stage
from tests.service.test_api_upload import post


def _samples(service) -> dict:
    r = service.client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    out = {}
    for family in text_string_to_metric_families(r.text):
        for s in family.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def _upload(service, simulated) -> str:
    folder = simulated.folders[0]
    r = post(service, (folder / "video.mp4").read_bytes(), (folder / "gps.csv").read_bytes())
    assert r.status_code == 202
    return r.json()["id"]


def test_metrics_show_latencies_segments_by_status_and_queue_depth(service, simulated):
    _upload(service, simulated)
    service.client.get("/segments/nothing", headers=service.auth())
    m = _samples(service)
    count = "lanemap_http_request_duration_seconds_count"
    posted = (("method", "POST"), ("route", "/segments"), ("status", "202"))
    assert m[(count, posted)] == 1
    looked = (("method", "GET"), ("route", "/segments/{segment_id}"), ("status", "404"))
    assert m[(count, looked)] == 1  # the route's template, not the id asked for
    assert m[("lanemap_segments", (("status", "uploaded"),))] == 1
    assert m[("lanemap_queue_depth", (("queue", "calibration"),))] == 1
    assert m[("lanemap_queue_depth", (("queue", "lanes"),))] == 0


def test_workers_count_stage_durations_and_failures(service, simulated):
    seg_id = _upload(service, simulated)

    def broken(ctx, segment_id):
        raise SegmentFailedError("the video is unreadable")

    def value(name, **labels):
        return REGISTRY.get_sample_value(name, labels) or 0.0

    runs = value("lanemap_task_duration_seconds_count", task="broken", outcome="failed")
    failures = value("lanemap_task_failures_total", task="broken", kind="failed")
    assert run_stage(None, broken, seg_id, service.ctx) == "failed"
    assert value("lanemap_task_duration_seconds_count", task="broken", outcome="failed") == (
        runs + 1
    )
    assert value("lanemap_task_failures_total", task="broken", kind="failed") == failures + 1
    assert _samples(service)[("lanemap_segments", (("status", "failed"),))] == 1


def test_every_log_line_of_a_segments_processing_carries_its_id(service, simulated):
    seg_id = _upload(service, simulated)
    lines = []

    class Keep(logging.Handler):
        def emit(self, record):
            lines.append(self.format(record))

    handler = Keep()
    handler.addFilter(SegmentFilter())
    handler.setFormatter(JsonFormatter())
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    try:
        assert run_stage(None, run_calibration, seg_id, service.ctx) in (
            "calibrated", "insufficient_rotation"
        )  # fmt: skip
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)
    ours = [json.loads(x) for x in lines]
    ours = [x for x in ours if x["logger"].startswith("mapping_service")]
    assert len(ours) >= 3  # started, decoded, ended
    assert all(x["segment_id"] == seg_id for x in ours), ours
    assert any("decoded" in x["message"] for x in ours)
