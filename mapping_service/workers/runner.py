"""Running a Celery worker the way the architecture page says (solo pool: one task at a time,
the networks loaded once, CUDA-safe), with the reconciler on a timer beside it, and running
the API server and such a worker in one process for the embedded default."""

from __future__ import annotations

import logging
import os
import threading
import warnings

log = logging.getLogger(__name__)


def _reconcile_forever(stop: threading.Event, period_s: float) -> None:
    from mapping_service.segments.blob_refs import sweep_stale_holds
    from mapping_service.workers.context import worker_context
    from mapping_service.workers.tasks import reconcile

    while not stop.wait(period_s):
        try:
            ctx = worker_context()
            ids = reconcile(ctx)
            if ids:
                log.warning("re-enqueued %d stuck segment(s): %s", len(ids), ", ".join(ids))
            if gone := sweep_stale_holds(ctx.sessions, ctx.store):
                log.warning("removed %d blob(s) that died uploads or deletions held", gone)
        except Exception:  # the database may be briefly away; try again next period
            log.exception("reconciling failed")


def run_worker(
    queues: list[str], reconcile_period_s: float, hostname: str | None = None,
    metrics_port: int | None = None, verbose: bool = False,
) -> None:  # fmt: skip
    """Blocks until the worker is told to stop (SIGINT/SIGTERM: it finishes its task first).
    With ``metrics_port``, its task metrics are served there for Prometheus. Celery's banner
    and its superuser warning are shown with ``verbose`` only (one line says the latter)."""
    from mapping_service.workers import tasks  # noqa: F401 (registers the tasks)
    from mapping_service.workers.celery_app import celery_app

    if metrics_port:
        from prometheus_client import start_http_server

        start_http_server(metrics_port)

    stop = threading.Event()
    timer = threading.Thread(
        target=_reconcile_forever, args=(stop, reconcile_period_s), daemon=True
    )
    timer.start()
    argv = ["worker", "--pool=solo", "--concurrency=1", "--loglevel=INFO", "-Q", ",".join(queues)]
    if not verbose:
        argv.insert(0, "--quiet")  # celery's own option, before the sub-command
        if os.geteuid() == 0:
            from celery.exceptions import SecurityWarning

            warnings.simplefilter("ignore", SecurityWarning)
            log.warning("the worker runs as root; in production run it as a user of its own")
    if hostname:
        argv.append(f"--hostname={hostname}")
    try:
        celery_app.worker_main(argv)
    finally:
        stop.set()


def recover_embedded() -> list[str]:
    """At the embedded service's start nothing is running, so a segment in a non-final status
    was cut off by the last stop (a SIGKILL leaves its task unacknowledged, and the embedded
    broker never redelivers it): each is enqueued again now rather than after
    ``stuck_after_s``. Returns their ids."""
    from mapping_service.core.queue import clear_embedded_queues
    from mapping_service.workers.context import worker_context
    from mapping_service.workers.tasks import reconcile

    ctx = worker_context()
    dropped = clear_embedded_queues(ctx.settings.resolved_broker_url)
    ids = reconcile(ctx, stuck_after_s=0)
    if ids or dropped:
        log.warning("at start: %d segment(s) enqueued again (%s); %d message(s) of the last "
                    "run dropped", len(ids), ", ".join(ids), dropped)  # fmt: skip
    return ids


def serve_embedded(
    app, host: str, port: int, queues: list[str], period_s: float, verbose: bool = False
) -> None:
    """The API on a thread and a worker in the main thread (Celery wants the signals); what
    the last stop cut off is enqueued again first."""
    import uvicorn

    recover_embedded()
    server = uvicorn.Server(
        uvicorn.Config(app, host=host, port=port, log_config=None, timeout_keep_alive=75)
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        run_worker(queues, period_s, hostname="embedded@%h", verbose=verbose)
    finally:
        server.should_exit = True
        thread.join(timeout=10)
