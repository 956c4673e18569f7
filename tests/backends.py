"""The test suite's back ends (PostgreSQL with PostGIS, Redis, an S3 API server, Chromium,
root for a small file system): a test that lacks one skips, or falls back to SQLite and the
in-process broker, unless ``LANEMAP_REQUIRE_BACKENDS=1`` (set in CI), under which it fails
instead, so that a CI machine without one cannot pass while leaving those paths untested."""

from __future__ import annotations

import os

import pytest

SWITCH = "LANEMAP_REQUIRE_BACKENDS"


def required() -> bool:
    return os.environ.get(SWITCH) == "1"


def missing(why: str) -> None:
    """Skips the test, or fails it where the back ends are required."""
    if required():
        pytest.fail(f"{why} ({SWITCH}=1: every back end must be here)", pytrace=False)
    pytest.skip(why)


def env_or_fallback(name: str, fallback: str) -> str:
    """The URL in ``name``, or ``fallback`` (SQLite, the in-process broker) where the back
    ends are not required."""
    url = os.environ.get(name)
    if url:
        return url
    if required():
        pytest.fail(f"{name} is not set ({SWITCH}=1: the tests must not fall back)", pytrace=False)
    return fallback
