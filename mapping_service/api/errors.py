"""Every error the API gives is JSON ``{"error", "field", "message"}`` with a 4xx status that
says what to fix; a fault of the service itself is a 500 with no traceback in the body."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy import exc as db_errors
from starlette.exceptions import HTTPException as StarletteHTTPException

from mapping_service.api.rate_limits import LimitExceededError
from mapping_service.core.blob_store import BlobTooLargeError, StorageFullError
from mapping_service.core.errors import ApiError
from mapping_service.segments.service import IdempotencyConflictError
from mapping_service.segments.upload_checks import UploadRejectedError

log = logging.getLogger(__name__)
NAMES = {400: "bad_request", 401: "unauthorized", 403: "forbidden", 404: "not_found",
         405: "method_not_allowed", 409: "not_ready", 413: "too_large", 422: "invalid",
         429: "too_many_requests", 503: "unavailable", 507: "insufficient_storage"}  # fmt: skip


def error_response(code: int, message: str, field: str | None = None, headers=None, **extra):
    body = {"error": NAMES.get(code, "error"), "field": field, "message": message, **extra}
    return JSONResponse(body, status_code=code, headers=headers)


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def api_error(_: Request, exc: ApiError):
        return error_response(exc.code, exc.message, exc.field, exc.headers, **exc.extra)

    @app.exception_handler(LimitExceededError)
    async def limited(_: Request, exc: LimitExceededError):
        return error_response(429, str(exc), headers={"Retry-After": str(exc.retry_after_s)})

    @app.exception_handler(StorageFullError)
    async def full(_: Request, exc: StorageFullError):
        log.error("the blob store is full: uploads are refused")
        return error_response(507, exc.strerror, headers={"Retry-After": "600"})

    @app.exception_handler(UploadRejectedError)
    async def rejected(_: Request, exc: UploadRejectedError):
        return error_response(422, str(exc), exc.field)

    @app.exception_handler(BlobTooLargeError)
    async def too_large(_: Request, exc: BlobTooLargeError):
        return error_response(413, str(exc))

    @app.exception_handler(IdempotencyConflictError)
    async def conflict(_: Request, exc: IdempotencyConflictError):
        return error_response(422, str(exc), "Idempotency-Key")

    @app.exception_handler(RequestValidationError)
    async def invalid(_: Request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ())[1:]) or None
        return error_response(422, f"{where or 'request'}: {first.get('msg', 'invalid')}", where)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, exc: StarletteHTTPException):
        return error_response(exc.status_code, str(exc.detail))

    async def database_away(request: Request, exc: Exception):
        log.warning("database unavailable on %s %s: %s", request.method, request.url.path,
                    type(exc).__name__)  # fmt: skip
        return error_response(
            503, "the database is unavailable; try again shortly", headers={"Retry-After": "5"}
        )

    @app.exception_handler(db_errors.DataError)
    async def unstorable(request: Request, exc: Exception):
        # A value the database refuses to hold (a NUL in text on PostgreSQL, a number past its
        # range) that slipped past the checks: the caller's value, not a fault of the service.
        log.warning("the database refused a value on %s %s", request.method, request.url.path)
        return error_response(400, "a value in the request cannot be stored or looked up")

    # A connection refused, dropped or timed out (a restart, a failover): not the caller's
    # fault and not a bug; the pool reconnects by itself once the database is back.
    for kind in (db_errors.OperationalError, db_errors.InterfaceError,
                 db_errors.DisconnectionError, db_errors.TimeoutError):  # fmt: skip
        app.add_exception_handler(kind, database_away)

    @app.exception_handler(Exception)
    async def fault(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return error_response(500, "the service failed on this request; it has been logged")
