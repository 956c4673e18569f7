"""What a route is handed: the service's state (settings, sessions, blob store, queue, limits)
and a database session per request, committed when the route returns."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session, sessionmaker

from mapping_service.api.rate_limits import Limits
from mapping_service.api.upload_pacer import UploadPacer
from mapping_service.core.blob_store import BlobStore
from mapping_service.core.database import unit_of_work
from mapping_service.core.queue import Dispatcher
from mapping_service.core.settings import Settings


@dataclass
class ServiceState:
    settings: Settings
    sessions: sessionmaker[Session]
    store: BlobStore
    dispatcher: Dispatcher
    limits: Limits
    pacer: UploadPacer


def state(request: Request) -> ServiceState:
    return request.app.state.lanemap


def db_session(request: Request) -> Iterator[Session]:
    """A session per request, committed when the route returns (rolled back if it raises)."""
    with unit_of_work(state(request).sessions) as session:
        yield session


SessionDep = Annotated[Session, Depends(db_session)]
