"""The worker processes' Celery application, made from this process's settings (the tasks
register on it; ``celery -A mapping_service.workers.celery_app`` finds it)."""

from __future__ import annotations

from mapping_service.core.queue import make_celery
from mapping_service.core.settings import get_settings

celery_app = make_celery(get_settings())
