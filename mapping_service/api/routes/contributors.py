"""``/contributors/me``: a contributor's own data. ``DELETE /contributors/me/data`` removes
every segment they uploaded, with what was made of it (``contributor_data``)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool

from mapping_service.api.auth import require_contributor
from mapping_service.api.deps import state
from mapping_service.api.schemas import DataDeleted, error_responses
from mapping_service.contributors.data import delete_data

router = APIRouter(tags=["contributors"])


@router.delete(
    "/contributors/me/data", status_code=202, response_model=DataDeleted,
    responses=error_responses(401, 403, 429),
    summary="delete everything you uploaded and what the map made of it",
    description="Your videos, GPS tracks, cameras and lane observations are deleted at once, "
    "with every map lane they went into; those lanes are then fused again from other "
    "contributors' traversals in the background (`refusing` map cells). Your API key stays valid.",
)  # fmt: skip
async def delete_my_data(request: Request):
    st = state(request)

    def forget():
        with st.sessions() as session:
            contributor_id = require_contributor(request, session).id
        return delete_data(st.sessions, st.store, st.dispatcher, contributor_id)

    done = await run_in_threadpool(forget)
    return DataDeleted(
        segments=done.segments, observations=done.observations, map_lanes=done.map_lanes,
        refusing=len(done.refuse_from),
    )  # fmt: skip
