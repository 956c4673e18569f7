"""The blob store on an S3-compatible object store (AWS S3, MinIO, ...): the same rules as
``LocalBlobStore``, for API processes and workers on several machines.

An upload streams into a multipart upload under ``tmp/<uuid>`` (parts of ``PART_BYTES``,
uploaded by a thread of the writer's own while the next part is received), hashed and
counted as it goes; past the size limit the multipart upload is aborted, so no partial
object is left. ``commit`` copies the finished object, server side, to ``sha256/<hex>``
after ``hold`` and deletes the temporary one; a blob smaller than one part is never a
multipart upload, it is put under its content key once it is hashed and held. The workers
read a blob as a local file: ``local_path`` downloads it once into ``cache_dir``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import queue
import threading
import uuid
from pathlib import Path

import boto3
from boto3.s3.transfer import TransferConfig
from botocore.config import Config
from botocore.exceptions import BotoCoreError, ClientError

from mapping_service.core.blob_store import (
    Hold,
    LocalBlobStore,
    PutsThroughWriter,
    StorageFullError,
    StoredBlob,
    admit,
)

#: S3 refuses parts under 5 MiB (but the last) and more than 10,000 parts: 80 GB at most.
PART_BYTES = 8 * 1024**2
#: Full parts waiting for the upload thread (memory: this many parts, one more being
#: uploaded and one being filled).
QUEUE_PARTS = 1
#: What S3-compatible stores answer for a full bucket, disk or quota.
FULL_CODES = {"EntityTooLarge", "QuotaExceeded", "XMinioStorageFull", "InsufficientStorage"}
#: CopyObject copies 5 GB at most; a larger blob is copied in parts (``UploadPartCopy``).
COPY = TransferConfig(multipart_threshold=4 * 1024**3, multipart_chunksize=512 * 1024**2)


def _code(err: BaseException) -> str:
    return err.response.get("Error", {}).get("Code", "") if isinstance(err, ClientError) else ""


def _storage_error(err: BaseException) -> BaseException:
    return StorageFullError() if _code(err) in FULL_CODES else err


class S3BlobWriter:
    """One blob being written to S3: ``write`` chunks, then ``commit`` (or ``abort``)."""

    def __init__(self, store: S3BlobStore, max_bytes: int | None):
        self.store, self.max_bytes = store, max_bytes
        self.tmp_key = f"tmp/{uuid.uuid4().hex}"
        self.upload_id: str | None = None  # the multipart upload, begun at the first full part
        self.parts: list[dict] = []
        self.buffer = bytearray()
        self.digest, self.size = hashlib.sha256(), 0
        self.queue: queue.Queue[bytes | None] = queue.Queue(QUEUE_PARTS)
        self.error: BaseException | None = None
        self.dropping = False  # aborted: the thread discards what is still queued
        self.queued = 0  # parts handed to the thread
        self.tmp_made = False  # the multipart upload completed into ``tmp_key``
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        s = self.store
        while (part := self.queue.get()) is not None:
            if self.error is not None or self.dropping:
                continue
            try:
                self.digest.update(part)
                if self.upload_id is None:
                    up = s.client.create_multipart_upload(Bucket=s.bucket, Key=self.tmp_key)
                    self.upload_id = up["UploadId"]
                n = len(self.parts) + 1
                r = s.client.upload_part(
                    Bucket=s.bucket, Key=self.tmp_key, UploadId=self.upload_id,
                    PartNumber=n, Body=part,
                )  # fmt: skip
                self.parts.append({"ETag": r["ETag"], "PartNumber": n})
            except BaseException as err:  # re-raised on the caller's thread
                self.error = _storage_error(err)

    def write(self, chunk: bytes) -> None:
        admit(self, len(chunk))
        self.buffer += chunk
        if len(self.buffer) >= PART_BYTES:
            self.queue.put(bytes(self.buffer))
            self.buffer = bytearray()
            self.queued += 1

    def _stop(self) -> None:
        if self.thread.is_alive():
            self.queue.put(None)
            self.thread.join()

    def commit(self, hold: Hold | None = None) -> StoredBlob:
        s = self.store
        try:
            small = self.queued == 0  # nothing sent: one PUT, straight under the content key
            if not small and self.buffer:
                self.queue.put(bytes(self.buffer))  # the last part may be short
            self._stop()
            if self.error is not None:
                raise self.error
            if small:
                self.digest.update(self.buffer)
            hexdigest = self.digest.hexdigest()
            key = f"sha256/{hexdigest}"
            try:
                if not small:
                    s.client.complete_multipart_upload(
                        Bucket=s.bucket, Key=self.tmp_key, UploadId=self.upload_id,
                        MultipartUpload={"Parts": self.parts},
                    )  # fmt: skip
                    self.upload_id, self.tmp_made = None, True
                if hold is not None:
                    hold(key)
                if small:
                    s.client.put_object(Bucket=s.bucket, Key=key, Body=bytes(self.buffer))
                else:  # the same content lands on the same key
                    src = {"Bucket": s.bucket, "Key": self.tmp_key}
                    s.client.copy(src, s.bucket, key, Config=COPY)
            except ClientError as err:
                raise _storage_error(err) from None
            return StoredBlob(key, self.size, hexdigest)
        finally:
            self.abort()

    def abort(self) -> None:
        """Removes what this writer made (the multipart upload, the temporary object), as
        far as the store answers: a lifecycle rule on ``tmp/`` catches what a crash left."""
        self.dropping = True
        self._stop()
        self.buffer = bytearray()
        s = self.store
        with contextlib.suppress(ClientError, BotoCoreError):
            if self.upload_id is not None:
                s.client.abort_multipart_upload(
                    Bucket=s.bucket, Key=self.tmp_key, UploadId=self.upload_id
                )
            self.upload_id = None
            if self.tmp_made:
                s.client.delete_object(Bucket=s.bucket, Key=self.tmp_key)
            self.tmp_made = False


class S3BlobStore(PutsThroughWriter):
    """Blobs as objects ``sha256/<digest>`` of ``bucket``, cached as files in ``cache_dir``."""

    def __init__(
        self,
        bucket: str,
        endpoint_url: str | None,
        region: str,
        access_key: str | None,
        secret_key: str | None,
        cache_dir: Path,
    ):
        self.bucket, self.region = bucket, region
        # MinIO and other self-hosted stores answer on one host name, not one per bucket.
        style = "path" if endpoint_url else "auto"
        self.client = boto3.client(
            "s3",
            endpoint_url=endpoint_url,
            region_name=region,
            aws_access_key_id=access_key,
            aws_secret_access_key=secret_key,
            config=Config(s3={"addressing_style": style}, retries={"mode": "standard"}),
        )
        self.cache = LocalBlobStore(cache_dir)  # its ``tmp`` holds downloads in progress

    def ensure_bucket(self) -> None:
        """Creates the bucket if it is missing."""
        try:
            self.client.head_bucket(Bucket=self.bucket)
            return
        except ClientError as err:
            if _code(err) not in ("404", "NoSuchBucket", "NotFound"):
                raise
        extra = {}
        if self.region != "us-east-1":
            extra["CreateBucketConfiguration"] = {"LocationConstraint": self.region}
        try:
            self.client.create_bucket(Bucket=self.bucket, **extra)
        except ClientError as err:  # another process made it first
            if _code(err) not in ("BucketAlreadyOwnedByYou", "BucketAlreadyExists"):
                raise

    def writer(self, max_bytes: int | None = None) -> S3BlobWriter:
        return S3BlobWriter(self, max_bytes)

    def local_path(self, key: str) -> Path:
        """The blob as a local file, downloaded on first use (``FileNotFoundError`` if the
        bucket has no such blob). Refuses anything that is not ``sha256/<64 hex>``."""
        path = self.cache.local_path(key)
        if path.is_file():
            return path
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.cache.root / "tmp" / f"{uuid.uuid4().hex}.part"
        try:
            self.client.download_file(self.bucket, key, str(tmp))
            os.replace(tmp, path)
        except ClientError as err:
            if _code(err) in ("404", "NoSuchKey", "NotFound"):
                raise FileNotFoundError(f"no blob {key} in bucket {self.bucket}") from None
            raise
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
        return path

    def exists(self, key: str) -> bool:
        self.cache.local_path(key)  # the key's check
        try:
            self.client.head_object(Bucket=self.bucket, Key=key)
        except ClientError as err:
            if _code(err) in ("404", "NoSuchKey", "NotFound"):
                return False
            raise
        return True

    def delete(self, key: str) -> None:
        self.cache.local_path(key)
        self.client.delete_object(Bucket=self.bucket, Key=key)
        self.cache.delete(key)
