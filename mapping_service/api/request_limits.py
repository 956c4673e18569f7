"""Limits on a request before any route sees it: the total size of its headers (a server
that buffers them has no limit of its own), answered 431 as RFC 6585 says."""

from __future__ import annotations

import json

#: All of a request's header names and values together. Browsers and HTTP clients send a few
#: KiB; an API key, an Idempotency-Key and cookies fit many times over.
MAX_HEADER_BYTES = 32 * 1024


class HeaderLimit:
    """ASGI middleware: a request whose headers pass ``max_bytes`` gets 431 and is not read."""

    def __init__(self, app, max_bytes: int = MAX_HEADER_BYTES):
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            size = sum(len(k) + len(v) for k, v in scope.get("headers", ()))
            if size > self.max_bytes:
                await _refuse(send, size, self.max_bytes)
                return
        await self.app(scope, receive, send)


async def _refuse(send, size: int, limit: int) -> None:
    body = json.dumps({
        "error": "headers_too_large", "field": "headers",
        "message": f"the request's headers hold {size} bytes; at most {limit} are accepted",
    }).encode()  # fmt: skip
    headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
    await send({"type": "http.response.start", "status": 431, "headers": headers})
    await send({"type": "http.response.body", "body": body})
