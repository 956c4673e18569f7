"""What an upload must pass before LaneMap accepts it as a segment. Before any of the video is
decoded: a container known by its first bytes (MP4/QuickTime, Matroska/WebM, AVI, MPEG-TS),
opened with that demuxer only (FFmpeg probing its hundreds of formats on a stranger's file
is attack surface), a video stream in an allowed codec, and a size, length and frame count
under the limits (the worker's decoding child checks this again, ``video_sandbox``). Then the
video decodes (every packet read, the first frames decoded, at a known rate and size), the
GPS file parses and its fixes are sane (``geometry.gps_files``), and the track covers the
video. Each failure is an ``UploadRejectedError`` naming the form field and what to fix, for
a 4xx answer."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import av

from geometry.gps_files import GpsFormatError, read_track
from geometry.gps_track import GpsTrack
from mapping_service.core.names import unprintable

MIN_FRAMES = 2
#: Frames decoded at upload to show the stream decodes (the worker decodes the rest).
DECODED_FRAMES = MIN_FRAMES
#: The end of an indexed video read at upload, seconds.
TAIL_S = 1.0
#: The share of the video's duration the GPS track must cover.
MIN_OVERLAP = 0.5


class UploadRejectedError(ValueError):
    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass(frozen=True)
class VideoInfo:
    frames: int
    fps: float
    width: int
    height: int

    @property
    def duration_s(self) -> float:
        return self.frames / self.fps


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


def _indexed_tail_ok(container, stream) -> bool:
    """Whether the packets of a stream's last ``TAIL_S`` seconds are all in the file, whole,
    as its index (an MP4's sample table) promises: a truncated or cut file ends early or with
    a packet the demuxer marks corrupt."""
    tb, start = float(stream.time_base), stream.start_time or 0
    frame = 1.0 / float(stream.average_rate) / tb  # one frame, in time-base units
    container.seek(max(start, start + stream.duration - int(TAIL_S / tb)), stream=stream)
    last = None
    for p in container.demux(stream):
        if p.size == 0 or p.pts is None:
            continue
        if p.is_corrupt:
            return False
        last = p.pts if last is None else max(last, p.pts)
    return last is not None and last + 1.5 * frame >= start + stream.duration


def probe_video(path: Path, limits: VideoLimits | None = None) -> VideoInfo:
    """Checks the container and stream (``open_video``), decodes the first
    ``DECODED_FRAMES`` frames and makes sure the rest is there: a video with an index (MP4's
    sample table) must hold the packets of its last seconds, and the index gives the frame
    count; any other is read packet by packet, and counted (and the count limited). Decoding
    (or even reading) all of a long upload would make the request as slow as the lane
    worker."""
    limits = limits or VideoLimits()
    try:
        container, stream = open_video(path, limits)
        with container:
            rate = stream.average_rate or stream.guessed_rate
            if not rate or float(rate) <= 0:
                raise UploadRejectedError("video", "the video has no frame rate")
            indexed = bool(stream.frames and stream.duration)
            frames, decoded, size = 0, 0, None
            for packet in container.demux(stream):
                if packet.size == 0:
                    continue  # the demuxer's end-of-stream flush packet
                frames += 1
                if frames > limits.max_frames:
                    raise UploadRejectedError(
                        "video", f"the video has over {limits.max_frames} frames; at most that"
                    )
                if decoded < DECODED_FRAMES:
                    for frame in packet.decode():
                        decoded += 1
                        size = (frame.width, frame.height)
                        if size[0] * size[1] > limits.max_pixels:  # headers can lie
                            raise UploadRejectedError("video", "frames larger than allowed")
                elif indexed:
                    break
            if indexed:
                if not _indexed_tail_ok(container, stream):
                    raise UploadRejectedError(
                        "video", "the file is cut short: its last frames are missing"
                    )
                frames = stream.frames
    except UploadRejectedError:
        raise
    except (av.error.FFmpegError, UnicodeDecodeError, ValueError) as err:
        raise UploadRejectedError("video", f"the file does not decode as video ({err})") from None
    if frames < MIN_FRAMES or size is None:
        raise UploadRejectedError(
            "video", f"the video has {frames} frames of which {decoded} decode; at least 2"
        )
    info = VideoInfo(frames, float(rate), *size)
    if info.duration_s > limits.max_duration_s:
        raise UploadRejectedError(
            "video",
            f"the video lasts {info.duration_s:.0f} s; at most {limits.max_duration_s:.0f} s",
        )
    return info


def check_track(path: Path, video: VideoInfo, start: datetime | None = None) -> GpsTrack:
    """The parsed track, if it covers at least ``MIN_OVERLAP`` of the video (its times are
    seconds from the first frame, recorded at ``start`` where known)."""
    try:
        track = read_track(path, start)
    except GpsFormatError as err:
        raise UploadRejectedError("gps", str(err)) from None
    covered = min(track.t[-1], video.duration_s) - max(track.t[0], 0.0)
    if covered < MIN_OVERLAP * video.duration_s:
        raise UploadRejectedError(
            "gps",
            f"the track covers {max(covered, 0.0):.1f} s of the {video.duration_s:.1f} s video "
            f"(fixes from {track.t[0]:.1f} s to {track.t[-1]:.1f} s after the first frame); "
            f"at least {MIN_OVERLAP:.0%} is needed",
        )
    return track


def check_text_field(name: str, value: str | None) -> None:
    if value is not None and (problem := unprintable(value)):
        raise UploadRejectedError(name, problem)
