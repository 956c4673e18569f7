"""Reading ``POST /segments``'s multipart body as it arrives: the ``video`` and ``gps`` parts
stream into the blob store (hashed and counted, under their size limits) and the small text
fields are collected, so no upload is ever whole in memory or copied through a spool file."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header

from mapping_service.core.blob_store import BlobStore, BlobWriter, Hold
from mapping_service.core.errors import ApiError
from mapping_service.segments.service import ReceivedUpload
from mapping_service.segments.upload_checks import UploadRejectedError

FILE_FIELDS = ("video", "gps")
TEXT_FIELDS = ("device_id", "recorded_at")
MAX_TEXT_BYTES = 1024
#: RFC 2046: a boundary has 1 to 70 characters.
MAX_BOUNDARY = 70
#: What may follow the closing boundary (an epilogue, ignored).
MAX_EPILOGUE_BYTES = 64 * 1024
FEED_BYTES = 64 * 1024
#: A part's headers, all together, and how many a part may have.
MAX_HEADER_BYTES = 8192
MAX_HEADERS = 16


class _Receiver:
    """The parser's callbacks: one part at a time, routed by its ``Content-Disposition``."""

    def __init__(self, store: BlobStore, limits: dict[str, int]):
        self.store, self.limits = store, limits
        self.upload = ReceivedUpload()
        self.writers: list[BlobWriter] = []
        #: File parts received whole, their blobs not yet committed (commit flushes and
        #: fsyncs: ``receive_upload`` does it off the event loop, which it would block).
        self.finished: list[tuple[str, BlobWriter]] = []
        self._header_name, self._header_value = b"", b""
        self._headers: dict[bytes, bytes] = {}
        self._name: str | None = None
        self._writer: BlobWriter | None = None
        self._text: bytearray | None = None
        self.open_part = False  # a part begun and not ended
        self.ended = False  # the closing boundary was read
        self.epilogue = 0  # bytes received after it (a little is allowed, as RFC 2046 says)

    def callbacks(self) -> dict:
        return {
            "on_part_begin": self.part_begin,
            "on_header_field": lambda d, s, e: self._add("_header_name", d[s:e]),
            "on_header_value": lambda d, s, e: self._add("_header_value", d[s:e]),
            "on_header_end": self.header_end,
            "on_headers_finished": self.headers_finished,
            "on_part_data": self.part_data,
            "on_part_end": self.part_end,
            "on_end": self.end,
        }

    def _add(self, attr: str, data: bytes) -> None:
        value = getattr(self, attr) + data
        if len(value) > MAX_HEADER_BYTES:
            raise UploadRejectedError("body", f"a part's header is over {MAX_HEADER_BYTES} bytes")
        setattr(self, attr, value)

    def end(self) -> None:
        self.ended = True

    def part_begin(self) -> None:
        self.open_part = True
        self._headers, self._name, self._writer, self._text = {}, None, None, None

    def header_end(self) -> None:
        if len(self._headers) >= MAX_HEADERS:
            raise UploadRejectedError("body", f"a part has more than {MAX_HEADERS} headers")
        self._headers[self._header_name.strip().lower()] = self._header_value.strip()
        self._header_name, self._header_value = b"", b""

    def headers_finished(self) -> None:
        _, params = parse_options_header(self._headers.get(b"content-disposition", b""))
        name = params.get(b"name", b"").decode("utf-8", "replace")
        if name in self.upload.fields or any(n == name for n, _ in self.finished):
            raise UploadRejectedError(name, "the field is given more than once")
        self._name = name
        if name in FILE_FIELDS:
            self._writer = self.store.writer(self.limits[name])
            self.writers.append(self._writer)
        elif name in TEXT_FIELDS:
            self._text = bytearray()
        else:
            known = ", ".join(FILE_FIELDS + TEXT_FIELDS)
            raise UploadRejectedError(name or "form", f"unknown form field; the fields are {known}")

    def part_data(self, data: bytes, start: int, end: int) -> None:
        if self._writer is not None:
            self._writer.write(data[start:end])
        elif self._text is not None:
            self._text += data[start:end]
            if len(self._text) > MAX_TEXT_BYTES:
                raise UploadRejectedError(self._name, f"longer than {MAX_TEXT_BYTES} bytes")

    def part_end(self) -> None:
        self.open_part = False
        if self._writer is not None:
            self.finished.append((self._name, self._writer))
        elif self._text is not None:
            try:
                self.upload.fields[self._name] = self._text.decode("utf-8").strip()
            except UnicodeDecodeError:
                raise UploadRejectedError(self._name, "not UTF-8 text") from None


async def receive_upload(
    content_type: str,
    body: AsyncIterator[bytes],
    store: BlobStore,
    limits: dict[str, int],
    hold: Hold,
) -> ReceivedUpload:
    """Parses the body. Each blob is held (``hold``) before it appears under its key. On any
    error the blob being written is removed; the caller discards what its holds hold.

    The parser, and the blob writers behind it (which may wait on a disk or an S3 server),
    run on a worker thread, one received chunk at a time, never on the event loop."""
    kind, params = parse_options_header(content_type or "")
    if kind != b"multipart/form-data" or b"boundary" not in params:
        raise UploadRejectedError(
            "body", "send multipart/form-data with the parts video, gps (and optionally "
            "device_id, recorded_at)"
        )  # fmt: skip
    if not 0 < len(params[b"boundary"]) <= MAX_BOUNDARY:
        raise ApiError(400, f"a multipart boundary has 1 to {MAX_BOUNDARY} characters", "body")
    receiver = _Receiver(store, limits)
    parser = MultipartParser(params[b"boundary"], receiver.callbacks())
    try:
        async for chunk in body:
            await asyncio.to_thread(_feed, parser, receiver, chunk)
            if receiver.epilogue > MAX_EPILOGUE_BYTES:
                raise UploadRejectedError(
                    "body", f"more than {MAX_EPILOGUE_BYTES} bytes after the closing boundary"
                )
        parser.finalize()
        if receiver.open_part:
            raise MultipartParseError("it ends in the middle of a part")
        for name, writer in receiver.finished:
            receiver.upload.blobs[name] = await asyncio.to_thread(writer.commit, hold)
    except MultipartParseError as err:
        await asyncio.to_thread(_abort, receiver)
        raise UploadRejectedError("body", f"the multipart body is malformed ({err})") from None
    except BaseException:
        await asyncio.shield(asyncio.to_thread(_abort, receiver))
        raise
    return receiver.upload


def _feed(parser: MultipartParser, receiver: _Receiver, chunk: bytes) -> None:
    """One chunk, in slices, so that what follows the closing boundary is counted (the parser
    drops it silently) to within one slice."""
    for at in range(0, len(chunk), FEED_BYTES):
        if receiver.ended:
            receiver.epilogue += len(chunk) - at
            return
        parser.write(chunk[at : at + FEED_BYTES])


def _abort(receiver: _Receiver) -> None:
    for w in receiver.writers:
        w.abort()
