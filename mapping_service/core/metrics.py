"""Prometheus metrics. The API's ``/metrics``: request latencies by route (an ASGI
middleware: no per-request cost past a clock read and a histogram update), and, read when
scraped, segments by status and the messages waiting in each queue. A worker's own
``--metrics-port``: each stage's duration by outcome, and its failures and retries."""

from __future__ import annotations

import time

from prometheus_client import CollectorRegistry, Counter, Histogram
from prometheus_client.core import GaugeMetricFamily
from sqlalchemy import func, select

from mapping_service.core.tables import Segment

LATENCY_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 300)

#: The worker's metrics (one registry a process: the default one, served by its port).
TASK_SECONDS = Histogram(
    "lanemap_task_duration_seconds", "a worker stage's duration", ["task", "outcome"],
    buckets=(1, 5, 15, 30, 60, 120, 300, 600, 1800, 3600),
)  # fmt: skip
TASK_FAILURES = Counter(
    "lanemap_task_failures_total", "stages that failed their segment or are retried after a "
    "fault", ["task", "kind"],
)  # fmt: skip


class RequestMetrics:
    """ASGI middleware: each HTTP request's duration, by method, route template and status."""

    def __init__(self, app, registry: CollectorRegistry):
        self.app = app
        self.seconds = Histogram(
            "lanemap_http_request_duration_seconds", "API request latency",
            ["method", "route", "status"], buckets=LATENCY_BUCKETS, registry=registry,
        )  # fmt: skip

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started, status = time.perf_counter(), [500]

        async def send_status(message):
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", None) or "unmatched"
            self.seconds.labels(scope["method"], path, str(status[0])).observe(
                time.perf_counter() - started
            )


class ServiceCollector:
    """Read at each scrape: segments by status (the database) and queue depths (the broker);
    a back end that does not answer leaves its metric out rather than failing the scrape."""

    def __init__(self, state, queues: tuple[str, ...]):
        self.state, self.queues = state, queues

    def collect(self):
        try:
            with self.state.sessions() as s:
                counts = s.execute(select(Segment.status, func.count()).group_by(Segment.status))
                by_status = dict(counts.all())
        except Exception:  # the database is away: /readyz says so
            by_status = None
        if by_status is not None:
            g = GaugeMetricFamily("lanemap_segments", "segments by status", labels=["status"])
            for status, n in sorted(by_status.items()):
                g.add_metric([status], n)
            yield g
        app = getattr(self.state.dispatcher, "app", None)
        if app is None:
            return
        try:
            depth = {}
            with app.connection_for_read() as conn:
                conn.ensure_connection(max_retries=1, timeout=2)
                for q in self.queues:  # declared as the workers declare them (no-op if there)
                    depth[q] = conn.default_channel.queue_declare(q).message_count
        except Exception:  # the broker is away
            return
        g = GaugeMetricFamily("lanemap_queue_depth", "messages waiting", labels=["queue"])
        for q, n in depth.items():
            g.add_metric([q], n)
        yield g
