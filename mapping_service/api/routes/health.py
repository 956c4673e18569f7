"""Liveness and readiness (``/readyz`` answers 503 until the database and the broker answer)
and the Prometheus metrics (``/metrics``)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from sqlalchemy import text

from mapping_service.api.deps import state
from mapping_service.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health, summary="the API process is up")
def healthz() -> Health:
    return Health(status="ok")


def _check(fn) -> str:
    try:
        fn()
        return "ok"
    except Exception as err:  # any failure to reach it is the answer itself
        return f"unreachable: {type(err).__name__}: {err}"[:300]


@router.get("/readyz", response_model=Health, responses={503: {"model": Health}})
def readyz(request: Request):
    """The database and the broker are reachable."""
    st = state(request)

    def database():
        with st.sessions() as s:
            s.execute(text("SELECT 1"))

    def broker():
        app = getattr(st.dispatcher, "app", None)
        if app is not None:
            with app.connection_for_write() as conn:
                conn.ensure_connection(max_retries=1, timeout=2)

    checks = {"database": _check(database), "broker": _check(broker)}
    ok = all(v == "ok" for v in checks.values())
    body = Health(status="ok" if ok else "unavailable", checks=checks)
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)


@router.get(
    "/metrics", response_class=Response, summary="Prometheus metrics",
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}}},
)  # fmt: skip
def metrics(request: Request) -> Response:
    """Request latencies by route, segments by status and queue depths, in Prometheus's text
    format (the workers serve their task durations and failures on their own port)."""
    return Response(generate_latest(request.app.state.metrics), media_type=CONTENT_TYPE_LATEST)
