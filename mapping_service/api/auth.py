"""Who is calling and what they may do: an API key in ``Authorization: Bearer <key>`` or
``X-API-Key``, its scope (``api_keys.SCOPES``) and its request rate (``rate_limits``)."""

from __future__ import annotations

from fastapi import Request

from mapping_service.contributors.keys import allows, contributor_for_key
from mapping_service.core.errors import ApiError
from mapping_service.core.tables import Contributor

CHALLENGE = {"WWW-Authenticate": 'Bearer realm="lanemap"'}


def presented_key(request: Request) -> str | None:
    auth = request.headers.get("authorization", "")
    scheme, _, value = auth.partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    return request.headers.get("x-api-key") or None


def require_contributor(request: Request, session, scope: str = "upload") -> Contributor:
    """The key's contributor, if the key is valid, has ``scope`` and is within its rate."""
    key = presented_key(request)
    if key is None:
        raise ApiError(
            401, "an API key is needed: send 'Authorization: Bearer <key>' or 'X-API-Key: "
            "<key>' (an operator makes one with 'lanemap keys create NAME')", headers=CHALLENGE
        )  # fmt: skip
    contributor = contributor_for_key(session, key)
    if contributor is None:
        raise ApiError(
            401, "the API key is unknown or revoked. Keys are kept in this server's database: "
            "make one with 'lanemap keys create NAME' given the same --data-dir (or "
            "LANEMAP_DATA_DIR / LANEMAP_DATABASE_URL) as 'lanemap serve'; it says on its "
            "standard error which database it wrote to", headers=CHALLENGE,
        )  # fmt: skip
    if not allows(contributor, scope):
        raise ApiError(403, f"this key has no '{scope}' scope (it has {contributor.scopes})")
    request.app.state.lanemap.limits.request(contributor.key_prefix)
    return contributor
