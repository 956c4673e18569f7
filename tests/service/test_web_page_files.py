"""The web page as the API serves it: at /ui/ (and / sends you there), with every script and
style it names served from the project itself, under a Content-Security-Policy that allows
nothing from elsewhere. (The page's behaviour is tested in Chromium: tests/browser.)"""

from __future__ import annotations

import re

from mapping_service.api.routes.web import WEB_DIR


def test_the_root_sends_you_to_the_page(service):
    for path in ("/", "/ui"):
        r = service.client.get(path, follow_redirects=False)
        assert r.status_code == 307 and r.headers["location"] == "/ui/"


def test_the_page_and_everything_it_names_come_from_this_server(service):
    r = service.client.get("/ui/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    csp = r.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "script-src 'self'" in csp
    assert r.headers["x-content-type-options"] == "nosniff"
    named = re.findall(r'(?:src|href)="([^"#]+)"', r.text)
    assert "vendor/maplibre-gl-csp.js" in named and "main.js" in named
    for ref in named:
        if ref.startswith("data:"):
            continue
        assert not re.match(r"[a-z]+://", ref), ref
        assert service.client.get(f"/ui/{ref}").status_code == 200, ref


def test_the_pages_own_files_name_no_other_server():
    """Its scripts import only one another; the only URL in them is SVG's namespace."""
    for path in WEB_DIR.glob("*.*"):
        text = path.read_text()
        urls = set(re.findall(r"[a-z]+://[^\s\"'`)]+", text)) - {"http://www.w3.org/2000/svg"}
        assert not urls, (path.name, urls)
        for module in re.findall(r'from "([^"]+)"', text):
            assert module.startswith("./") and (WEB_DIR / module[2:]).is_file(), module


def test_a_missing_page_file_is_a_plain_404(service):
    assert service.client.get("/ui/no-such-file.js").status_code == 404
    # Sent as written (httpx would resolve a plain ".."), so the static files see them;
    # mapping_service/api/routes/web.py is one folder above the page's.
    for path in (
        "/ui/%2e%2e/routes_web.py",
        "/ui/..%2froutes_web.py",
        "/ui/%2e%2e%2froutes_web.py",
    ):
        r = service.client.get(path)
        assert r.status_code == 404 and "PageFiles" not in r.text, path


def test_the_frames_and_the_page_name_and_colour_categories_alike():
    """Drawn frames (``frame_previews``) and the page's map (``lane_style.js``) use one table
    of category names and one of colours."""
    from geometry.openlane import CATEGORY_NAMES
    from mapping_service.workers.frame_previews import CATEGORY_COLOURS, OTHER_COLOUR

    js = (WEB_DIR / "lane_style.js").read_text()
    names = dict(re.findall(r'(\d+): "([^"]+)"', js.split("export const CATEGORIES")[1][:900]))
    assert {int(k): v for k, v in names.items()} == CATEGORY_NAMES
    groups = re.findall(r"\[\[([\d, ]+)\], \"(#[0-9a-f]{6})\"", js)
    assert [(tuple(int(c) for c in cats.split(",")), colour) for cats, colour in groups] == list(
        CATEGORY_COLOURS
    )
    assert f'OTHER_COLOUR = "{OTHER_COLOUR}"' in js
