"""The Celery application, configured as the architecture page says: late acks, a task
whose worker dies is given back to the queue, one message prefetched at a time, no result
backend (the segment's row in the database is the source of truth).

The broker is Redis (or RabbitMQ) in production and a SQLite file through kombu's SQLAlchemy
transport in the embedded default."""

from __future__ import annotations

from typing import Protocol

from celery import Celery
from kombu import Queue
from sqlalchemy import create_engine, inspect, text

from mapping_service.core.settings import Settings

QUEUES = ("calibration", "lanes", "map")
#: The tasks' names, the one place they are spelled (workers register them, the API sends them).
CALIBRATE_TASK = "calibration.fit_segment"
LANES_TASK = "lanes.detect_segment"
FUSE_TASK = "map.fuse_area"
REFUSE_TASK = "map.refuse_area"
RECONCILE_TASK = "segments.reconcile"
ROUTES = {
    CALIBRATE_TASK: {"queue": "calibration"},
    LANES_TASK: {"queue": "lanes"},
    FUSE_TASK: {"queue": "map"},
    REFUSE_TASK: {"queue": "map"},
    RECONCILE_TASK: {"queue": "calibration"},
}


class Dispatcher(Protocol):
    def send(self, task: str, segment_id: str) -> None: ...


class CeleryDispatcher:
    def __init__(self, app):
        self.app = app

    def send(self, task: str, segment_id: str) -> None:
        self.app.send_task(task, args=[segment_id])


def make_celery(settings: Settings) -> Celery:
    app = Celery("lanemap", broker=settings.resolved_broker_url)
    app.conf.update(
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_ignore_result=True,
        task_queues=[Queue(q) for q in QUEUES],
        task_routes=ROUTES,
        task_default_queue="calibration",
        broker_connection_retry_on_startup=True,
        worker_hijack_root_logger=False,
        beat_schedule={"reconcile": {"task": RECONCILE_TASK, "schedule": 300.0}},
    )
    if settings.resolved_broker_url.startswith(("redis", "rediss")):
        # A segment takes minutes; Redis gives an unacknowledged message to another worker
        # only after this long, so it must outlast the longest task. (The SQLAlchemy
        # transport hands its options to create_engine, so it gets none.)
        app.conf.broker_transport_options = {"visibility_timeout": 4 * 3600}
    app.conf.imports = ("mapping_service.workers.tasks",)
    return app


def clear_embedded_queues(broker_url: str) -> int:
    """The embedded broker (kombu's SQLAlchemy transport) keeps every delivered message, acked
    or not, as an invisible row, and never gives an unacknowledged one back. At the start of
    the embedded service, when no worker runs, every message of the stage queues is dropped
    (the segments' rows are the source of truth: ``reconcile`` sends each non-final one
    again, once) and so is every delivered one of the other queues (what was waiting there
    is kept). Returns how many rows went. Other brokers redeliver by themselves: nothing is
    done."""
    if not broker_url.startswith("sqla+"):
        return 0
    engine = create_engine(broker_url.removeprefix("sqla+"))
    try:
        with engine.begin() as conn:
            if not inspect(conn).has_table("kombu_message"):
                return 0
            stages = text(
                "DELETE FROM kombu_message WHERE visible = :no OR queue_id IN "
                "(SELECT id FROM kombu_queue WHERE name IN ('calibration', 'lanes'))"
            )
            return conn.execute(stages, {"no": False}).rowcount or 0
    finally:
        engine.dispose()
