"""Which frames of a video form the pairs that rotations and motions are measured over.

OpenLane's frames come at 10 Hz, and the Depth3DLane paper's per-pair yaw r_z (and so its
threshold r_z_min) is measured over 0.1 s. Uploads come at 10-60 fps; pairing frame t with
frame t + k, k = max(1, round(fps * 0.1 s)), keeps every pair spanning about 0.1 s.
"""

from __future__ import annotations

import numpy as np

REFERENCE_SPAN_S = 0.1  # OpenLane's frame interval


def pair_offset(fps: float) -> int:
    """How many frames apart the two frames of a pair are at ``fps``."""
    if fps <= 0:
        raise ValueError(f"frame rate must be positive, got {fps}")
    return max(1, round(fps * REFERENCE_SPAN_S))


#: The baselines of the focal-length pairs, in pair offsets (0.1 s at 10 Hz up to 1.5 s): a
#: long gentle curve turns as far over 1.5 s as a town corner over 0.1 s.
BASELINE_LINKS = (1, 2, 3, 5, 8, 12, 15)


def baseline_pairs(links: int, baselines: tuple[int, ...] = BASELINE_LINKS):
    """Index pairs ``(i, j)`` into a chain of ``links + 1`` frames, each frame ``pair_offset``
    apart: every start paired with the frame each baseline later (two ``(M,)`` int arrays,
    ordered by baseline, then start)."""
    starts, ends = [], []
    for m in baselines:
        i = list(range(0, links + 1 - m))
        starts += i
        ends += [a + m for a in i]
    return np.asarray(starts, dtype=int), np.asarray(ends, dtype=int)
