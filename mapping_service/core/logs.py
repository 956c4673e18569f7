"""Structured logs: one JSON object a line (time, level, logger, message, and the segment
being processed on every line logged while a worker stage or an upload works on it), so
that an operator can follow one segment through every process with one filter."""

from __future__ import annotations

import contextlib
import contextvars
import json
import logging
import logging.config
from datetime import UTC, datetime

_segment: contextvars.ContextVar[str | None] = contextvars.ContextVar("segment_id", default=None)


@contextlib.contextmanager
def segment_context(segment_id: str):
    """Every log record made inside carries ``segment_id``."""
    token = _segment.set(segment_id)
    try:
        yield
    finally:
        _segment.reset(token)


class SegmentFilter(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if getattr(record, "segment_id", None) is None:
            record.segment_id = _segment.get()
        return True


class NoQueryFilter(logging.Filter):
    """The access log's path without its query string: a key sent as ``?api_key=`` (refused,
    but sent all the same) or any other secret a client puts in a URL is never written."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str):
            record.args = (*args[:2], args[2].split("?", 1)[0], *args[3:])
        return True


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        line = {
            "time": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        if getattr(record, "segment_id", None):
            line["segment_id"] = record.segment_id
        if record.exc_info:
            line["exception"] = self.formatException(record.exc_info)
        return json.dumps(line, ensure_ascii=False)


def logging_config(fmt: str = "json", level: str = "INFO") -> dict:
    """A ``logging.config.dictConfig`` dict: the root logger writes to standard error, as JSON
    lines (``fmt="json"``) or as text; uvicorn's loggers pass their lines up to it. (A dict,
    so that uvicorn applies it again in each worker process it starts.)"""
    text = {"format": "%(asctime)s %(levelname)s %(name)s %(message)s"}
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "filters": {"segment": {"()": SegmentFilter}, "no_query": {"()": NoQueryFilter}},
        "formatters": {"line": {"()": JsonFormatter} if fmt == "json" else text},
        "handlers": {
            "stderr": {
                "class": "logging.StreamHandler",
                "stream": "ext://sys.stderr",
                "formatter": "line",
                "filters": ["segment"],
            },
        },
        "root": {"handlers": ["stderr"], "level": level},
        "loggers": {
            "uvicorn": {"handlers": [], "propagate": True},
            "uvicorn.error": {"handlers": [], "propagate": True},
            "uvicorn.access": {"handlers": [], "propagate": True, "filters": ["no_query"]},
        },
    }


def configure_logging(fmt: str = "json", level: str = "INFO") -> None:
    logging.config.dictConfig(logging_config(fmt, level))
