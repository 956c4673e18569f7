"""Change (``fusion.change``): a line repainted away is retired once enough traversals drove
past it without seeing it; every other line, and the line itself before then, stays."""

from __future__ import annotations

import dataclasses
from datetime import timedelta

import numpy as np

from fusion.fuse import fuse
from tests.fusion.test_fuse import _errors
from tests.fusion.world import LINES, START, traversal

REMOVED = 4  # LINES[4]: the dashed line right of the centre


def _drives(before: int, after: int):
    """``before`` traversals of the street as it was, then ``after`` of it with one line
    repainted away, an hour apart."""
    rng = np.random.default_rng(11)
    out = []
    for i in range(before + after):
        lines = LINES if i < before else tuple(ln for k, ln in enumerate(LINES) if k != REMOVED)
        t = traversal(f"seg-{i:02d}", (0.0, 0.0), rng, device=f"cam-{i % 3}", lines=lines)
        out.append(dataclasses.replace(t, seen_at=START + timedelta(hours=i)))
    return out


def _by_line(result) -> dict[int, object]:
    return {_errors(lane.points)[0]: lane for lane in result.lanes}


def test_a_line_repainted_away_retires_after_three_traversals_miss_it():
    lanes = _by_line(fuse(_drives(before=5, after=3)))
    assert set(lanes) == set(range(len(LINES)))
    gone = lanes[REMOVED]
    assert gone.missed_since_seen == 3 and gone.retired
    assert all(not ln.retired and ln.missed_since_seen == 0
               for k, ln in lanes.items() if k != REMOVED)  # fmt: skip


def test_two_misses_do_not_retire_a_line():
    lanes = _by_line(fuse(_drives(before=5, after=2)))
    assert lanes[REMOVED].missed_since_seen == 2 and not lanes[REMOVED].retired
