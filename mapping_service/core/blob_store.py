"""Where uploaded videos and GPS tracks live: a ``BlobStore`` interface and its local-disk
implementation (the embedded default; ``s3_store`` is the S3-compatible one, for workers on
several machines).

An upload is streamed in chunks into a temporary file while it is hashed (SHA-256) and
counted, so no upload is ever whole in memory; past the size limit the write stops and
nothing is left behind. A finished blob is stored under its content hash, so the same bytes
uploaded twice are one blob.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import queue
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from mapping_service.core.settings import Settings


class BlobTooLargeError(ValueError):
    """The upload passed the configured size limit."""

    def __init__(self, limit: int):
        super().__init__(f"the upload is larger than the limit of {limit} bytes")
        self.limit = limit


class StorageFullError(OSError):
    """The blob store's disk (or quota) is full: the upload is refused and nothing is kept."""

    def __init__(self):
        super().__init__(errno.ENOSPC, "the service's storage is full; try again later")


FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def _storage_error(err: BaseException) -> BaseException:
    return StorageFullError() if isinstance(err, OSError) and err.errno in FULL else err


@dataclass(frozen=True)
class StoredBlob:
    key: str  # "sha256/<hex digest>"
    size: int
    sha256: str


#: Called with a blob's key once its content is hashed and before it appears under that key:
#: the caller records that its upload holds the blob, so that a concurrent refusal of the same
#: bytes does not delete it (``segments.blob_refs``).
Hold = Callable[[str], None]


class BlobWriter(Protocol):
    """One blob being written: ``write`` chunks, then ``commit`` (or ``abort``)."""

    def write(self, chunk: bytes) -> None: ...

    def commit(self, hold: Hold | None = None) -> StoredBlob: ...

    def abort(self) -> None: ...


class BlobStore(Protocol):
    def writer(self, max_bytes: int | None = None) -> BlobWriter: ...

    def put(
        self, chunks: Iterable[bytes], max_bytes: int | None = None, hold: Hold | None = None
    ) -> StoredBlob: ...

    def local_path(self, key: str) -> Path: ...

    def exists(self, key: str) -> bool: ...

    def delete(self, key: str) -> None: ...


def admit(writer, n: int) -> None:
    """Counts ``n`` more bytes into a writer with ``error``, ``size``, ``max_bytes`` and
    ``abort``: an error its thread met (a full disk, a refused part) or passing the size limit
    aborts it now, not at the end of the body."""
    if writer.error is not None:
        error = writer.error
        writer.abort()
        raise error
    writer.size += n
    if writer.max_bytes is not None and writer.size > writer.max_bytes:
        writer.abort()
        raise BlobTooLargeError(writer.max_bytes)


def write_all(writer: BlobWriter, chunks: Iterable[bytes], hold: Hold | None) -> StoredBlob:
    """Every chunk through ``writer`` and the blob committed; aborted if anything fails."""
    try:
        for chunk in chunks:
            writer.write(chunk)
    except BaseException:
        writer.abort()
        raise
    return writer.commit(hold)


class PutsThroughWriter:
    """``put`` for a store that has ``writer``: every chunk through one writer."""

    def put(
        self, chunks: Iterable[bytes], max_bytes: int | None = None, hold: Hold | None = None
    ) -> StoredBlob:
        return write_all(self.writer(max_bytes), chunks, hold)


class LocalBlobWriter:
    """Streams into ``root/tmp`` while hashing and counting; ``commit`` moves the file to its
    content address, ``abort`` (or passing the limit) removes it.

    Hashing and writing run on a thread of their own, fed through a short bounded queue, so
    that they overlap with receiving and parsing the request (both release the GIL on large
    buffers); the queue keeps at most ``QUEUE_CHUNKS`` chunks in memory."""

    QUEUE_CHUNKS = 16

    def __init__(self, store: LocalBlobStore, max_bytes: int | None):
        self.store, self.max_bytes = store, max_bytes
        self.tmp = store.root / "tmp" / f"{uuid.uuid4().hex}.part"
        self.tmp.parent.mkdir(parents=True, exist_ok=True)  # an operator may have cleared it
        self.out = self.tmp.open("wb")
        self.digest, self.size = hashlib.sha256(), 0
        self.queue: queue.Queue[bytes | None] = queue.Queue(self.QUEUE_CHUNKS)
        self.error: BaseException | None = None
        self.dropping = False  # aborted: the thread discards what is still queued
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        while (chunk := self.queue.get()) is not None:
            if self.error is None and not self.dropping:
                try:
                    self.digest.update(chunk)
                    self.out.write(chunk)
                except BaseException as err:  # re-raised on the caller's thread
                    self.error = _storage_error(err)

    def write(self, chunk: bytes) -> None:
        admit(self, len(chunk))
        self.queue.put(chunk if isinstance(chunk, bytes) else bytes(chunk))

    def _stop(self) -> None:
        if self.thread.is_alive():
            self.queue.put(None)
            self.thread.join()

    def commit(self, hold: Hold | None = None) -> StoredBlob:
        try:
            self._stop()
            if self.error is not None:
                raise self.error
            try:
                self.out.flush()
                os.fsync(self.out.fileno())
                self.out.close()
            except OSError as err:
                raise _storage_error(err) from None
            hexdigest = self.digest.hexdigest()
            key = f"sha256/{hexdigest}"
            final = self.store.local_path(key)
            final.parent.mkdir(parents=True, exist_ok=True)
            if hold is not None:
                hold(key)
            os.replace(self.tmp, final)  # atomic; the same content lands on the same name
            return StoredBlob(key, self.size, hexdigest)
        finally:
            self.abort()

    def abort(self) -> None:
        self.dropping = True
        self._stop()
        with contextlib.suppress(OSError):  # a buffer a full disk refused: dropped anyway
            self.out.close()
        self.tmp.unlink(missing_ok=True)


class LocalBlobStore(PutsThroughWriter):
    """Blobs as files under ``root``: ``sha256/ab/<digest>``, written through ``root/tmp``."""

    def __init__(self, root: Path):
        self.root = Path(root)
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)

    def writer(self, max_bytes: int | None = None) -> LocalBlobWriter:
        return LocalBlobWriter(self, max_bytes)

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

    def sweep_partial(self, older_than_s: float) -> int:
        """Removes the temporary files of uploads that died mid-way (a SIGKILL, a power cut):
        those not written to for ``older_than_s``. Returns how many."""
        cutoff, removed = time.time() - older_than_s, 0
        for part in (self.root / "tmp").glob("*.part"):
            with contextlib.suppress(FileNotFoundError):  # finished meanwhile
                if part.stat().st_mtime <= cutoff:
                    part.unlink()
                    removed += 1
        return removed

    def delete(self, key: str) -> None:
        self.local_path(key).unlink(missing_ok=True)


def blob_store_for(settings: Settings) -> BlobStore:
    """The configured store: ``LocalBlobStore`` under ``blob_dir``, or ``S3BlobStore`` on the
    configured bucket (created if missing), cached under ``data_dir/blob-cache``."""
    if settings.blob_store == "local":
        return LocalBlobStore(settings.blob_dir)
    from mapping_service.core.s3_store import S3BlobStore  # boto3 only where it is used

    store = S3BlobStore(
        settings.s3_bucket,
        settings.s3_endpoint_url,
        settings.s3_region,
        settings.s3_access_key_id,
        settings.s3_secret_access_key,
        cache_dir=settings.data_dir / "blob-cache",
    )
    store.ensure_bucket()
    return store
