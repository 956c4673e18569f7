"""Contributors' API keys: ``lm_<prefix>_<secret>``, shown once and stored as the SHA-256 of
the whole key (the secret is 32 random bytes, so a plain hash suffices); the prefix finds the
row without scanning."""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from mapping_service.db_models import Contributor


@dataclass(frozen=True)
class NewKey:
    contributor_id: int
    name: str
    key: str  # shown once; only its hash is kept


def _sha256(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def create_key(session: Session, name: str) -> NewKey:
    prefix = secrets.token_hex(6)
    key = f"lm_{prefix}_{secrets.token_urlsafe(32)}"
    row = Contributor(name=name, key_prefix=prefix, key_sha256=_sha256(key))
    session.add(row)
    session.flush()
    return NewKey(row.id, name, key)


def contributor_for_key(session: Session, key: str) -> Contributor | None:
    """The contributor a key belongs to, or None for an unknown, malformed or revoked key."""
    parts = key.split("_")
    if len(parts) < 3 or parts[0] != "lm":
        return None
    row = session.scalar(select(Contributor).where(Contributor.key_prefix == parts[1]))
    if row is None or row.revoked_at is not None:
        return None
    return row if hmac.compare_digest(row.key_sha256, _sha256(key)) else None
