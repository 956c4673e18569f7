"""Which frames of a video form the pairs that rotations and motions are measured over.

OpenLane's frames come at 10 Hz, and the Depth3DLane paper's per-pair yaw r_z (and so its
threshold r_z_min) is measured over 0.1 s. Uploads come at 10-60 fps; pairing frame t with
frame t + k, k = max(1, round(fps * 0.1 s)), keeps every pair spanning about 0.1 s.
"""

from __future__ import annotations

REFERENCE_SPAN_S = 0.1  # OpenLane's frame interval


def pair_offset(fps: float) -> int:
    """How many frames apart the two frames of a pair are at ``fps``."""
    if fps <= 0:
        raise ValueError(f"frame rate must be positive, got {fps}")
    return max(1, round(fps * REFERENCE_SPAN_S))
