"""What an upload must pass before LaneMap accepts it as a segment: the video decodes (every
packet read, the first frames decoded, at a known rate and size), the GPS file parses and its
fixes are sane (``geometry.gps_files``), and the track covers the video. Each failure is an
``UploadRejectedError`` naming the form field and what to fix, for a 4xx answer."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import av

from geometry.gps_files import GpsFormatError, read_track
from geometry.gps_track import GpsTrack

MIN_FRAMES = 2
#: Frames decoded at upload to show the stream decodes (the worker decodes the rest).
DECODED_FRAMES = MIN_FRAMES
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


def probe_video(path: Path) -> VideoInfo:
    """Reads every packet of the video stream (a truncated or corrupt file fails here) and
    decodes the first ``DECODED_FRAMES`` frames; the frame count is the count of packets.
    Decoding all of a long upload would make the request as slow as the lane worker."""
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise UploadRejectedError("video", "the file has no video stream")
            stream = container.streams.video[0]
            rate = stream.average_rate or stream.guessed_rate
            frames, decoded, size = 0, 0, None
            for packet in container.demux(stream):
                if packet.size == 0:
                    continue  # the demuxer's end-of-stream flush packet
                frames += 1
                if decoded < DECODED_FRAMES:
                    for frame in packet.decode():
                        decoded += 1
                        size = (frame.width, frame.height)
    except UploadRejectedError:
        raise
    except (av.error.FFmpegError, UnicodeDecodeError, ValueError) as err:
        raise UploadRejectedError("video", f"the file does not decode as video ({err})") from None
    if frames < MIN_FRAMES or size is None:
        raise UploadRejectedError(
            "video", f"the video has {frames} frames of which {decoded} decode; at least 2"
        )
    if not rate or float(rate) <= 0:
        raise UploadRejectedError("video", "the video has no frame rate")
    return VideoInfo(frames, float(rate), *size)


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
