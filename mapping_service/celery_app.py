"""The Celery application, configured as the architecture page says: late acks, a task
whose worker dies is given back to the queue, one message prefetched at a time, no result
backend (the segment's row in the database is the source of truth).

The broker is Redis (or RabbitMQ) in production and a SQLite file through kombu's SQLAlchemy
transport in the embedded default."""

from __future__ import annotations

from celery import Celery
from kombu import Queue

from mapping_service.settings import Settings, get_settings

QUEUES = ("calibration", "lanes", "map")
ROUTES = {
    "calibration.fit_segment": {"queue": "calibration"},
    "lanes.detect_segment": {"queue": "lanes"},
    "map.fuse_area": {"queue": "map"},
    "map.refuse_area": {"queue": "map"},
    "segments.reconcile": {"queue": "calibration"},
}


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
        beat_schedule={"reconcile": {"task": "segments.reconcile", "schedule": 300.0}},
    )
    if settings.resolved_broker_url.startswith(("redis", "rediss")):
        # A segment takes minutes; Redis gives an unacknowledged message to another worker
        # only after this long, so it must outlast the longest task. (The SQLAlchemy
        # transport hands its options to create_engine, so it gets none.)
        app.conf.broker_transport_options = {"visibility_timeout": 4 * 3600}
    app.conf.imports = ("mapping_service.tasks",)
    return app


celery_app = make_celery(get_settings())
