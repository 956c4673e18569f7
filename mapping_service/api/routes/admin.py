"""``/admin/keys``: operators (keys with the ``admin`` scope) make and revoke API keys. A
revoked key is refused from its next request on: keys are looked up on every request."""

from __future__ import annotations

from fastapi import APIRouter, Path, Request
from fastapi.responses import Response

from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import SessionDep
from mapping_service.api.schemas import KeyRequest, NewKey, error_responses
from mapping_service.contributors.keys import create_key, revoke_key
from mapping_service.core.errors import ApiError

router = APIRouter(tags=["admin"])
ERRORS = error_responses(400, 401, 403, 404, 422, 429)
MAX_ID = 2**31 - 1


@router.post(
    "/admin/keys", status_code=201, response_model=NewKey, responses=ERRORS,
    summary="make an API key (admin)",
)  # fmt: skip
def make_key(body: KeyRequest, request: Request, session: SessionDep) -> NewKey:
    require_contributor(request, session, "admin")
    new = create_key(session, body.name, body.scopes)
    return NewKey(contributor_id=new.contributor_id, name=new.name, scopes=body.scopes, key=new.key)


@router.delete(
    "/admin/keys/{contributor_id}", status_code=204, response_class=Response, responses=ERRORS,
    summary="revoke a contributor's API key at once (admin); their data stays",
)  # fmt: skip
def revoke(
    request: Request, session: SessionDep, contributor_id: int = Path(ge=1, le=MAX_ID)
) -> Response:
    require_contributor(request, session, "admin")
    if not revoke_key(session, contributor_id):
        raise ApiError(404, f"no contributor {contributor_id}", "contributor_id")
    return Response(status_code=204)
