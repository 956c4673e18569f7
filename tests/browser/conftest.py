"""The web page in a real browser: Debian's Chromium (``/usr/bin/chromium``, or
``LANEMAP_CHROMIUM``) driven by Playwright, headless, WebGL on SwiftShader, against the
service run as separate processes (API and workers as docker-compose starts them) with a
segment uploaded over HTTP and taken through the real stages onto the map."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass

import pytest

from mapping_service.cli.http_client import LaneMapClient
from tests.backends import missing
from tests.service.live import LiveEnvironment, map_a_segment

#: WebGL with no GPU: Chromium's software renderer, which it asks to be enabled by name.
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu-sandbox"]
DESKTOP = {"width": 1280, "height": 800}
PHONE = {"width": 390, "height": 844}


def chromium_path() -> str:
    path = os.environ.get("LANEMAP_CHROMIUM") or shutil.which("chromium")
    if not path:
        missing(
            "the browser tests need Chromium: apt-get install chromium (or set LANEMAP_CHROMIUM)"
        )
    return path


@pytest.fixture(scope="session")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        yield b
        b.close()


@dataclass
class MappedService:
    url: str
    key: str
    client: LaneMapClient
    segment_id: str
    env: LiveEnvironment


@pytest.fixture(scope="session")
def mapped(tmp_path_factory, town_drive):
    """A live service with one segment mapped; one traversal publishes its lanes here. It
    lives through the session, so its workers listen on a Redis database index of their own
    (the other live tests use 13)."""
    env = LiveEnvironment(
        tmp_path_factory.mktemp("web"),
        broker_db=12,
        LANEMAP_PUBLISH_MIN_TRAVERSALS="1",
        LANEMAP_PUBLISH_MIN_DEVICES="1",
    )
    try:
        client, seg_id = map_a_segment(env, town_drive, "web-cam")
        yield MappedService(client.url, client.key, client, seg_id, env)
        client.close()
    finally:
        env.close()


class WatchedPage:
    """A fresh browser context (nothing stored) and its page; ``check()`` fails on a console
    error or on a request the page made to another origin."""

    def __init__(self, browser, mapped: MappedService, **context_options):
        self.context = browser.new_context(**context_options)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.elsewhere: list[str] = []
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        own = (mapped.url + "/", "blob:", "data:")
        self.page.on(
            "request", lambda r: None if r.url.startswith(own) else self.elsewhere.append(r.url)
        )
        self.page.errors = self.errors

    def check(self) -> None:
        self.context.close()
        assert not self.errors, self.errors
        assert not self.elsewhere, f"the page loaded from elsewhere: {self.elsewhere}"


@pytest.fixture
def page(browser, mapped):
    watched = WatchedPage(browser, mapped, viewport=DESKTOP)
    yield watched.page
    watched.check()


@pytest.fixture
def phone_page(browser, mapped):
    watched = WatchedPage(browser, mapped, viewport=PHONE, is_mobile=True, has_touch=True)
    yield watched.page
    watched.check()


def wait_until(page, expression: str, timeout_s: float = 30.0) -> None:
    """Polls ``expression`` in the page until it is true. (Playwright's ``wait_for_function``
    evaluates a string inside the page, which the page's Content-Security-Policy forbids;
    ``evaluate`` goes through the debugging protocol.)"""
    import time

    end = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        if time.monotonic() > end:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {expression}")
        time.sleep(0.1)
