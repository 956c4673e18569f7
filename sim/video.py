"""H.264 in MP4, written frame by frame the way a dashcam does (PyAV's bundled libx264).

Reading videos back is ``model.inference.read_frames``: one decoder for the whole project.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np


class VideoWriter:
    """Writes RGB frames ``(H, W, 3) uint8`` to an H.264/MP4 file at a constant frame rate."""

    def __init__(self, path: Path, width: int, height: int, fps: float, crf: int = 20):
        if width % 2 or height % 2:
            raise ValueError(
                f"H.264 with 4:2:0 chroma needs an even frame size, got {width}x{height}"
            )
        self._container = av.open(str(path), mode="w", format="mp4")
        self._stream = self._container.add_stream(
            "libx264", rate=Fraction(fps).limit_denominator(1001)
        )
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuv420p"
        # One encoder thread and fixed settings: the same frames give the same bytes. x264's
        # macroblock-tree rate control is off: with it, identical frames came out as different
        # bytes from one run to the next (6 distinct files in 12 encodes of a 192x128 clip;
        # 1 in 12 without it).
        self._stream.options = {
            "crf": str(crf),
            "preset": "veryfast",
            "threads": "1",
            "x264-params": "mbtree=0",
        }
        self._stream.codec_context.thread_count = 1

    def write(self, rgb: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
