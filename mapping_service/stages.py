"""What every worker stage does on starting: the segment's status and progress set, the
attempt counted, and a segment whose stages keep dying refused for good. A worker killed in
the middle (out of memory on a huge video, say) gives its message back to the queue, so
without a limit the same segment would kill worker after worker."""

from __future__ import annotations

from sqlalchemy.orm import Session

from mapping_service import segment_repository as repo
from mapping_service.db_models import Segment


class SegmentFailedError(Exception):
    """The segment cannot be processed (bad data, not a passing fault): no retry."""


def start_stage(session: Session, seg: Segment, status: str, total: int, max_attempts: int):
    """Marks ``seg`` as in ``status`` with ``total`` frames to do; raises
    ``SegmentFailedError`` once its stages have been started ``max_attempts`` times."""
    if seg.attempts >= max_attempts:
        raise SegmentFailedError(
            f"gave up after {seg.attempts} attempts: the worker stopped in the middle of the "
            "segment each time (a video too large for the worker's memory?)"
        )
    repo.set_status(session, seg.id, status, 0, total)
    repo.count_attempt(session, seg.id)
