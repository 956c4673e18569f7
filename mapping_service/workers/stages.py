"""What the worker stages share: how a stage starts (the segment's status and progress set,
the attempt counted, and a segment whose stages keep dying refused for good: a worker killed
in the middle, out of memory on a huge video say, gives its message back to the queue, so
without a limit the same segment would kill worker after worker), and the frames a stage
works on."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sqlalchemy.orm import Session

from geometry.frame_pairs import pair_offset
from mapping_service.core.tables import Segment
from mapping_service.segments import repository as repo

#: Widest frames the stages work on; wider videos are decoded resized.
MAX_WIDTH = 960


class SegmentFailedError(Exception):
    """The segment cannot be processed (bad data, not a passing fault): no retry."""


def start_stage(session: Session, seg: Segment, status: str, total: int, max_attempts: int):
    """Marks ``seg`` as in ``status`` with ``total`` frames to do, and counts the stage's
    attempts (1 for a stage begun anew, one more each time the same stage starts again after a
    worker stopped in its middle); raises ``SegmentFailedError`` once this stage has been
    started ``max_attempts`` times."""
    again = seg.status == status
    if again and seg.attempts >= max_attempts:
        raise SegmentFailedError(
            f"gave up after {seg.attempts} attempts: the worker stopped in the middle of the "
            "segment each time (a video too large for the worker's memory?)"
        )
    repo.set_status(session, seg.id, status, 0, total)
    repo.count_attempt(session, seg.id, again)


@dataclass(frozen=True)
class WorkingFrames:
    """The frames a stage keeps: every ``every``-th of the video (consecutive ones about
    0.1 s apart, the span of the pose network's pairs), at most ``MAX_WIDTH`` wide."""

    frames: np.ndarray  # (N, h, w, 3) uint8
    fps: float  # of the kept frames
    every: int
    scale: tuple[float, float]  # kept frame size / video size, in x and y

    def K(self, K_video: np.ndarray) -> np.ndarray:
        """A camera matrix of the video, for the kept frames."""
        return np.diag([*self.scale, 1.0]) @ K_video


def read_working_frames(path: Path, fps: float, width: int, height: int) -> WorkingFrames:
    from model.inference import read_frames

    every = pair_offset(fps)
    size = None
    if width > MAX_WIDTH:
        size = (MAX_WIDTH, max(2, round(height * MAX_WIDTH / width)))
    frames, _ = read_frames(path, every=every, size=size)
    scale = (1.0, 1.0) if size is None else (size[0] / width, size[1] / height)
    return WorkingFrames(frames, fps / every, every, scale)
