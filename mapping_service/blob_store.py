"""Where uploaded videos and GPS tracks live: a ``BlobStore`` interface and its local-disk
implementation (the embedded default; an S3-compatible one serves production).

An upload is streamed in chunks into a temporary file while it is hashed (SHA-256) and
counted, so no upload is ever whole in memory; past the size limit the write stops and
nothing is left behind. A finished blob is stored under its content hash, so the same bytes
uploaded twice are one blob.
"""

from __future__ import annotations

import hashlib
import os
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol


class BlobTooLargeError(ValueError):
    """The upload passed the configured size limit."""

    def __init__(self, limit: int):
        super().__init__(f"the upload is larger than the limit of {limit} bytes")
        self.limit = limit


@dataclass(frozen=True)
class StoredBlob:
    key: str  # "sha256/<hex digest>"
    size: int
    sha256: str


class BlobStore(Protocol):
    def put(self, chunks: Iterable[bytes], max_bytes: int | None = None) -> StoredBlob: ...

    def local_path(self, key: str) -> Path: ...

    def exists(self, key: str) -> bool: ...

    def delete(self, key: str) -> None: ...


class LocalBlobStore:
    """Blobs as files under ``root``: ``sha256/ab/<digest>``, written through ``root/tmp``."""

    def __init__(self, root: Path):
        self.root = Path(root)
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)

    def put(self, chunks: Iterable[bytes], max_bytes: int | None = None) -> StoredBlob:
        tmp = self.root / "tmp" / f"{uuid.uuid4().hex}.part"
        digest, size = hashlib.sha256(), 0
        try:
            with tmp.open("wb") as out:
                for chunk in chunks:
                    size += len(chunk)
                    if max_bytes is not None and size > max_bytes:
                        raise BlobTooLargeError(max_bytes)
                    digest.update(chunk)
                    out.write(chunk)
                out.flush()
                os.fsync(out.fileno())
            hexdigest = digest.hexdigest()
            key = f"sha256/{hexdigest}"
            final = self.local_path(key)
            final.parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp, final)  # atomic; the same content lands on the same name
            return StoredBlob(key, size, hexdigest)
        finally:
            tmp.unlink(missing_ok=True)

    def local_path(self, key: str) -> Path:
        kind, _, digest = key.partition("/")
        if (
            kind != "sha256"
            or len(digest) != 64
            or not all(c in "0123456789abcdef" for c in digest)
        ):
            raise KeyError(f"not a blob key: {key!r}")
        return self.root / kind / digest[:2] / digest

    def exists(self, key: str) -> bool:
        return self.local_path(key).is_file()

    def delete(self, key: str) -> None:
        self.local_path(key).unlink(missing_ok=True)
