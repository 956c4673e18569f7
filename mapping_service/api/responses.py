"""Answers in media types other than plain JSON."""

from __future__ import annotations

from fastapi.responses import JSONResponse


class GeoJSONResponse(JSONResponse):
    """Ready GeoJSON text under RFC 7946's media type (a JSON response, so that the schema
    documents its model)."""

    media_type = "application/geo+json"

    def render(self, content) -> bytes:
        return content if isinstance(content, bytes) else content.encode()
