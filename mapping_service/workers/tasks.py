"""The Celery tasks. Each runs its stage for one segment and is safe to run twice (the
segment's row says what is done). A passing fault (a database or file error, a worker
restart) is retried with exponential backoff; bad data fails the segment with its reason.
``segments.reconcile`` re-enqueues segments whose status has not moved for too long."""

from __future__ import annotations

import logging
import time
from datetime import timedelta

from mapping_service.core.database import unit_of_work
from mapping_service.core.logs import segment_context
from mapping_service.core.metrics import TASK_FAILURES, TASK_SECONDS
from mapping_service.core.queue import (
    CALIBRATE_TASK,
    FUSE_TASK,
    LANES_TASK,
    RECONCILE_TASK,
    REFUSE_TASK,
)
from mapping_service.core.tables import utcnow
from mapping_service.map import fusion_repository as fusion_repo
from mapping_service.segments import repository as repo
from mapping_service.segments.status import FINAL, Status
from mapping_service.workers.calibration_stage import run_calibration
from mapping_service.workers.celery_app import celery_app
from mapping_service.workers.context import WorkerContext, worker_context
from mapping_service.workers.lane_stage import run_lanes
from mapping_service.workers.map_stage import refuse, run_fusion
from mapping_service.workers.stages import SegmentFailedError

log = logging.getLogger(__name__)
RETRY_BASE_S = 5.0
#: The task that moves a segment on from each non-final status.
NEXT_TASK = {
    Status.UPLOADED: CALIBRATE_TASK,
    Status.CALIBRATING: CALIBRATE_TASK,
    Status.CALIBRATED: LANES_TASK,
    Status.DETECTING: LANES_TASK,
}


def _fail(ctx: WorkerContext, segment_id: str, reason: str) -> str:
    """Fails the segment with ``reason``. Where fusion had stored its lines (they count in
    their cells from then on), they go, and those cells are fused again without them."""
    with unit_of_work(ctx.sessions) as s:
        fusion_repo.lock(s)
        seg = repo.get(s, segment_id, lock=True)
        if seg is None or seg.status in FINAL:  # deleted (or finished) under the stage
            return "missing" if seg is None else seg.status
        log.warning("segment failed: %s", reason)
        repo.set_status(s, segment_id, Status.FAILED, error=reason)
        cells = fusion_repo.drop_lines(s, [segment_id])
    for cell in cells:
        ctx.dispatcher.send(REFUSE_TASK, cell)
    return Status.FAILED


def run_stage(task, stage, segment_id: str, ctx: WorkerContext | None = None) -> str:
    """Runs ``stage`` for the segment: bad data fails it with its reason, any other error is
    retried with backoff until the retries are spent, then fails it. ``task`` is the bound
    Celery task (None when run outside one, as tests do)."""
    ctx = ctx or worker_context()
    name = getattr(stage, "__name__", "stage")
    with segment_context(segment_id):
        started = time.monotonic()
        retries = task.request.retries if task is not None else 0
        log.info("%s started (try %d)", name, retries + 1)
        try:
            outcome = stage(ctx, segment_id)
        except SegmentFailedError as err:
            outcome = _fail(ctx, segment_id, str(err))
        except Exception as err:
            if retries < ctx.settings.task_max_retries:
                log.exception("%s: retrying after a fault", name)
                TASK_FAILURES.labels(name, "retry").inc()
                countdown = RETRY_BASE_S * 2**retries
                raise task.retry(exc=err, countdown=countdown) from err
            outcome = _fail(ctx, segment_id, f"{type(err).__name__}: {err}")
        seconds = time.monotonic() - started
        log.info("%s ended: %s after %.1f s", name, outcome, seconds)
        TASK_SECONDS.labels(name, str(outcome)).observe(seconds)
        if outcome == Status.FAILED:
            TASK_FAILURES.labels(name, "failed").inc()
        return outcome


@celery_app.task(name=CALIBRATE_TASK, bind=True, max_retries=None)
def fit_segment(self, segment_id: str) -> str:
    return run_stage(self, run_calibration, segment_id)


@celery_app.task(name=LANES_TASK, bind=True, max_retries=None)
def detect_segment(self, segment_id: str) -> str:
    return run_stage(self, run_lanes, segment_id)


@celery_app.task(name=FUSE_TASK, bind=True, max_retries=None)
def fuse_area(self, segment_id: str) -> str:
    return run_stage(self, run_fusion, segment_id)


@celery_app.task(
    name=REFUSE_TASK, bind=True, autoretry_for=(Exception,), retry_backoff=RETRY_BASE_S,
    max_retries=5,
)  # fmt: skip
def refuse_area(self, cell_key: str) -> int:
    """Fuses a map cell again (data in it was deleted); faults are retried with backoff."""
    return refuse(worker_context(), cell_key)


def _next_task(seg) -> str:
    """What moves a stuck segment on: a segment whose lanes are all detected (and written)
    waits for fusion, not for detection again."""
    if seg.status == Status.DETECTING and seg.stage_total and seg.stage_done >= seg.stage_total:
        return FUSE_TASK
    return NEXT_TASK[Status(seg.status)]


def reconcile(ctx: WorkerContext, stuck_after_s: float | None = None) -> list[str]:
    """Re-enqueues each segment stuck in a non-final status (unchanged for ``stuck_after_s``,
    default the setting's); returns their ids."""
    wait = ctx.settings.stuck_after_s if stuck_after_s is None else stuck_after_s
    before = utcnow() - timedelta(seconds=wait)
    with unit_of_work(ctx.sessions) as s:
        stuck = [(seg.id, _next_task(seg)) for seg in repo.stuck(s, list(NEXT_TASK), before)]
        for seg_id, _ in stuck:
            repo.touch(s, seg_id)  # so that it is re-enqueued once per period
    for seg_id, task in stuck:
        ctx.dispatcher.send(task, seg_id)
    return [seg_id for seg_id, _ in stuck]


@celery_app.task(name=RECONCILE_TASK)
def reconcile_task() -> list[str]:
    return reconcile(worker_context())
