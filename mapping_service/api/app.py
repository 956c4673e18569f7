"""The FastAPI application: its state (settings, database, blob store, queue), its error
handlers and its routers. ``create_app()`` with no argument serves the configured service."""

from __future__ import annotations

from fastapi import FastAPI
from prometheus_client import CollectorRegistry

from mapping_service.api.deps import ServiceState
from mapping_service.api.errors import install_error_handlers
from mapping_service.api.rate_limits import Limits, counters_for
from mapping_service.api.request_limits import HeaderLimit
from mapping_service.api.routes.admin import router as admin
from mapping_service.api.routes.contributors import router as contributors
from mapping_service.api.routes.devices import router as devices
from mapping_service.api.routes.features import router as ogc_features
from mapping_service.api.routes.health import router as health
from mapping_service.api.routes.map import router as map_router
from mapping_service.api.routes.segment_views import router as segment_views
from mapping_service.api.routes.segments import router as segments
from mapping_service.api.routes.web import mount_page
from mapping_service.api.upload_pacer import UploadPacer
from mapping_service.core.blob_store import blob_store_for
from mapping_service.core.database import engine_for, session_factory
from mapping_service.core.metrics import RequestMetrics, ServiceCollector
from mapping_service.core.queue import QUEUES, CeleryDispatcher, Dispatcher, make_celery
from mapping_service.core.settings import Settings, get_settings

DESCRIPTION = """LaneMap turns dashcam video plus GPS from uncalibrated cameras into a lane-level
map. Contributors upload segments with an API key; anyone (or, if so configured, any key holder)
reads the fused map by bounding box as GeoJSON."""


def create_app(settings: Settings | None = None, dispatcher: Dispatcher | None = None) -> FastAPI:
    settings = settings or get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    if dispatcher is None:
        dispatcher = CeleryDispatcher(make_celery(settings))
    engine = engine_for(settings.resolved_database_url)
    app = FastAPI(title="LaneMap", version="0.1.0", description=DESCRIPTION)
    limits = Limits(
        counters_for(settings.resolved_limits_url),
        settings.key_requests_per_minute,
        settings.key_daily_upload_bytes,
    )
    app.state.lanemap = ServiceState(
        settings, session_factory(engine), blob_store_for(settings), dispatcher, limits,
        UploadPacer(settings.upload_bytes_per_s),
    )  # fmt: skip
    install_error_handlers(app)
    _document_errors_as_json(app)
    registry = CollectorRegistry()
    registry.register(ServiceCollector(app.state.lanemap, QUEUES))
    app.state.metrics = registry
    app.add_middleware(RequestMetrics, registry=registry)
    app.add_middleware(HeaderLimit)  # outermost: before anything reads the request
    for router in (segment_views, segments, map_router, ogc_features, contributors, admin, health):
        app.include_router(router)
    app.include_router(devices)
    mount_page(app)
    return app


def _document_errors_as_json(app: FastAPI) -> None:
    """FastAPI documents a route's error answers under its own media type (GeoJSON, a
    tile); every error is JSON (``api_errors``), so the schema says so."""
    plain = app.openapi

    def openapi() -> dict:
        if app.openapi_schema is None:
            doc = plain()
            for path in doc.get("paths", {}).values():
                for op in path.values():
                    for code, answer in op.get("responses", {}).items():
                        content = answer.get("content", {})
                        if code[0] in "45" and "application/json" not in content and content:
                            answer["content"] = {"application/json": next(iter(content.values()))}
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi
