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

from mapping_service.core.names import unprintable
from mapping_service.core.tables import Contributor, utcnow

#: What a key may do. ``upload``: send segments and see and delete one's own; ``read``: the
#: map, where it needs a key; ``admin``: everything, anyone's segments and raw data, and keys.
SCOPES = ("upload", "read", "admin")
DEFAULT_SCOPES = ("upload", "read")


MAX_NAME = 200


class KeyNameError(ValueError):
    """A key's name must be 1 to 200 printable characters."""


class ScopeError(ValueError):
    pass


@dataclass(frozen=True)
class NewKey:
    contributor_id: int
    name: str
    key: str  # shown once; only its hash is kept


def _sha256(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def parse_scopes(text: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    items = text.split(",") if isinstance(text, str) else list(text)
    scopes = tuple(dict.fromkeys(s.strip() for s in items if s.strip()))
    unknown = [s for s in scopes if s not in SCOPES]
    if unknown or not scopes:
        raise ScopeError(f"scopes are some of {', '.join(SCOPES)}; not {', '.join(unknown)}")
    return scopes


def scopes_of(row: Contributor) -> frozenset[str]:
    return frozenset(row.scopes.split(","))


def allows(row: Contributor, scope: str) -> bool:
    granted = scopes_of(row)
    return scope in granted or "admin" in granted


def create_key(session: Session, name: str, scopes=DEFAULT_SCOPES) -> NewKey:
    if not 0 < len(name) <= MAX_NAME:
        raise KeyNameError(f"a key's name has 1 to {MAX_NAME} characters")
    if problem := unprintable(name):
        raise KeyNameError(f"the key's name {problem}")
    prefix = secrets.token_hex(6)
    key = f"lm_{prefix}_{secrets.token_urlsafe(32)}"
    row = Contributor(
        name=name, key_prefix=prefix, key_sha256=_sha256(key), scopes=",".join(parse_scopes(scopes))
    )
    session.add(row)
    session.flush()
    return NewKey(row.id, name, key)


def revoke_key(session: Session, contributor_id: int) -> bool:
    """Revokes the contributor's key (their data stays); False if there is no such key. The
    next request with it is refused: keys are looked up on every request, never cached."""
    row = session.get(Contributor, contributor_id)
    if row is None:
        return False
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    return True


def contributor_for_key(session: Session, key: str) -> Contributor | None:
    """The contributor a key belongs to, or None for an unknown, malformed or revoked key."""
    parts = key.split("_")
    if len(parts) < 3 or parts[0] != "lm":
        return None
    row = session.scalar(select(Contributor).where(Contributor.key_prefix == parts[1]))
    if row is None or row.revoked_at is not None:
        return None
    return row if hmac.compare_digest(row.key_sha256, _sha256(key)) else None
