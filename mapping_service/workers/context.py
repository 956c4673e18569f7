"""What a worker process holds for all its tasks: settings, database sessions, the blob
store, the queue, and the networks, each loaded once on first use."""

from __future__ import annotations

import importlib
import logging
import time
from dataclasses import dataclass, field
from functools import lru_cache

from sqlalchemy.orm import Session, sessionmaker

from mapping_service.core.blob_store import BlobStore, blob_store_for
from mapping_service.core.database import engine_for, session_factory, unit_of_work
from mapping_service.core.queue import CeleryDispatcher, Dispatcher
from mapping_service.core.settings import Settings, get_settings
from mapping_service.segments import repository as repo

log = logging.getLogger(__name__)
PROGRESS_EVERY_S = 0.5


@dataclass
class WorkerContext:
    settings: Settings
    sessions: sessionmaker[Session]
    store: BlobStore
    dispatcher: Dispatcher
    _models: dict = field(default_factory=dict)
    _last_progress: dict = field(default_factory=dict)

    def estimator(self):
        if "estimator" not in self._models:
            from model.inference import NetworkCameraEstimator

            self._models["estimator"] = NetworkCameraEstimator(self.settings.depth_checkpoint)
        return self._models["estimator"]

    def detector(self):
        if "detector" not in self._models:
            self._models["detector"] = build_detector(self.settings)
        return self._models["detector"]

    def decode(self, path, fps: float, width: int, height: int):
        """The stage's frames (``stages.WorkingFrames``), decoded in a limited child process."""
        from mapping_service.workers.video_sandbox import DecodeLimits, decode_sandboxed

        limits = DecodeLimits.of(self.settings)
        started = time.monotonic()
        work = decode_sandboxed(path, fps, width, height, limits, self.settings.data_dir / "tmp")
        n, h, w = work.frames.shape[:3]
        log.info("decoded %d frames of %dx%d in %.1f s", n, w, h, time.monotonic() - started)
        return work

    def progress(self, segment_id: str, done: int, total: int) -> None:
        """Records a stage's progress (at most every ``PROGRESS_EVERY_S``, and at the end)."""
        now = time.monotonic()
        if done < total and now - self._last_progress.get(segment_id, 0.0) < PROGRESS_EVERY_S:
            return
        self._last_progress[segment_id] = now
        with unit_of_work(self.sessions) as s:
            repo.set_progress(s, segment_id, int(done), int(total))


def build_detector(settings: Settings):
    if settings.lane_detector_factory:
        module, _, name = settings.lane_detector_factory.partition(":")
        return getattr(importlib.import_module(module), name)()
    from model.inference import NetworkLaneDetector

    return NetworkLaneDetector(settings.lanes_checkpoint, settings.depth_checkpoint)


def make_context(settings: Settings, dispatcher: Dispatcher) -> WorkerContext:
    engine = engine_for(settings.resolved_database_url)
    return WorkerContext(settings, session_factory(engine), blob_store_for(settings), dispatcher)


@lru_cache
def worker_context() -> WorkerContext:
    """The context of this worker process (one per process, so the models load once)."""
    from mapping_service.workers.celery_app import celery_app

    return make_context(get_settings(), CeleryDispatcher(celery_app))
