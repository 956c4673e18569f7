"""What an uploaded video must be before any of it is decoded: a container LaneMap knows by
its first bytes (MP4/QuickTime, Matroska/WebM, AVI, MPEG-TS), opened with that demuxer only
(FFmpeg probing all of its hundreds of formats on a stranger's file is attack surface), a
video stream in an allowed codec, and a size, length and frame count under the limits. The
API checks this before it decodes the first frames; the worker's decoding child checks it
again (``video_sandbox``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import av

from mapping_service.upload_checks import UploadRejectedError

#: The codecs dashcams and phones write.
CODECS = frozenset({"h264", "hevc", "mpeg4", "vp8", "vp9", "av1", "mjpeg"})
_QUICKTIME_BOXES = (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip")


@dataclass(frozen=True)
class VideoLimits:
    max_duration_s: float = 3600.0
    max_pixels: int = 4096 * 2304  # 4K UHD and DCI 4K
    max_frames: int = 216_000  # an hour at 60 frames a second

    @classmethod
    def of(cls, settings) -> VideoLimits:
        return cls(settings.max_video_s, settings.max_video_pixels, settings.max_video_frames)


def container_of(path: Path) -> str:
    """The demuxer for the file's first bytes; refuses any other file."""
    with open(path, "rb") as f:
        head = f.read(400)
    if head[4:8] in _QUICKTIME_BOXES:
        return "mov"
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return "matroska"
    if head[:4] == b"RIFF" and head[8:12] == b"AVI ":
        return "avi"
    if len(head) > 376 and head[0] == head[188] == head[376] == 0x47:
        return "mpegts"
    raise UploadRejectedError(
        "video", "not a video container LaneMap reads (MP4/MOV, MKV/WebM, AVI or MPEG-TS)"
    )


def check_stream(stream, limits: VideoLimits) -> None:
    """Refuses a video stream whose codec, size, length or frame count (as its headers say,
    before a frame is decoded) is not allowed."""
    codec = stream.codec_context.name
    if codec not in CODECS:
        raise UploadRejectedError(
            "video", f"the video codec {codec} is not accepted; send one of {sorted(CODECS)}"
        )
    w, h = stream.codec_context.width, stream.codec_context.height
    if w <= 0 or h <= 0 or w * h > limits.max_pixels:
        raise UploadRejectedError(
            "video", f"the video is {w}x{h}; at most {limits.max_pixels} pixels a frame"
        )
    if stream.frames and stream.frames > limits.max_frames:
        raise UploadRejectedError(
            "video", f"the video has {stream.frames} frames; at most {limits.max_frames}"
        )
    if stream.duration and stream.time_base:
        seconds = float(stream.duration * stream.time_base)
        if seconds > limits.max_duration_s:
            raise UploadRejectedError(
                "video", f"the video lasts {seconds:.0f} s; at most {limits.max_duration_s:.0f} s"
            )


def open_video(path: Path, limits: VideoLimits):
    """The container and its first video stream, both checked; the caller closes it."""
    container = av.open(str(path), format=container_of(path))
    try:
        if not container.streams.video:
            raise UploadRejectedError("video", "the file has no video stream")
        stream = container.streams.video[0]
        check_stream(stream, limits)
    except BaseException:
        container.close()
        raise
    return container, stream
