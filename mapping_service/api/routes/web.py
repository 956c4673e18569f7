"""The web page (``/ui/``): the map and the contributor's segments, served from
``mapping_service/web`` with every script and style it uses (MapLibre GL JS is vendored:
``web/vendor``, BSD-3-Clause), so it loads nothing from elsewhere, which its
Content-Security-Policy holds it to."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

WEB_DIR = Path(__file__).resolve().parents[2] / "web"
#: Nothing from another origin; MapLibre's worker from this server, its images as blobs.
CSP = (
    "default-src 'self'; script-src 'self'; worker-src 'self' blob:; img-src 'self' blob: data:; "
    "style-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'none'; "
    "frame-ancestors 'none'; form-action 'self'"
)
PAGE_HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}

router = APIRouter(include_in_schema=False)


class PageFiles(StaticFiles):
    async def get_response(self, path, scope):
        response = await super().get_response(path, scope)
        response.headers.update(PAGE_HEADERS)
        return response


@router.api_route("/", methods=["GET", "HEAD"])
def home() -> RedirectResponse:
    return RedirectResponse("/ui/")


@router.api_route("/ui", methods=["GET", "HEAD"])
def page_folder() -> RedirectResponse:
    return RedirectResponse("/ui/")


def mount_page(app: FastAPI) -> None:
    app.include_router(router)
    app.mount("/ui", PageFiles(directory=WEB_DIR, html=True), name="ui")
