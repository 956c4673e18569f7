"""Depth3DLane's 3D lane anchors: straight lines in the ego frame (x right, y forward, z up)
cast from points across the road at a set of pitches and yaws.

An anchor starting at lateral position x0 with pitch p and yaw w runs
``x(y) = x0 + y tan(w)``, ``z(y) = y tan(p)`` (Anchor3DLane's ``AnchorGenerator``). Anchors that
leave the lateral extent for more than half of the dense y range (y = 1..100 m) are cut.

The paper casts its 45 start points "up to the maximum lateral extent" of 20 m, the extent of
its bird's-eye view; Anchor3DLane hard-codes +-30 m for both the start points and the cut.
This follows the paper (``LATERAL_EXTENT_M``); ``anchor_set`` takes the extent for the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LATERAL_EXTENT_M = 20.0
START_POINTS = 45
PITCHES_DEG = (0.0, 1.0, -1.0, 2.0, -2.0)
YAWS_DEG = (0.0, 1.0, -1.0, 3.0, -3.0, 5.0, -5.0, 7.0, -7.0, 10.0, -10.0, 15.0, -15.0, 20.0, -20.0)
DENSE_Y = np.linspace(1.0, 100.0, 100)  # the cut rule's y samples (m)
#: Where anchors and proposals are described (regression and outputs) and where features are
#: sampled along them (Anchor3DLane's OpenLane configuration).
ANCHOR_Y = np.arange(5.0, 101.0, 5.0)
FEATURE_Y = np.array([5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0])
KEEP_FRACTION = 0.5


@dataclass(frozen=True)
class AnchorSet:
    start_x: np.ndarray  # (M,) metres
    pitch: np.ndarray  # (M,) radians
    yaw: np.ndarray  # (M,) radians

    def __len__(self) -> int:
        return len(self.start_x)

    def points(self, y: np.ndarray = ANCHOR_Y) -> tuple[np.ndarray, np.ndarray]:
        """``x (M, N)`` and ``z (M, N)`` of every anchor at the forward distances ``y (N,)``."""
        y = np.asarray(y, dtype=float)
        x = self.start_x[:, None] + y[None] * np.tan(self.yaw)[:, None]
        z = y[None] * np.tan(self.pitch)[:, None]
        return x, z


def anchor_set(
    extent_m: float = LATERAL_EXTENT_M,
    starts: int = START_POINTS,
    pitches_deg: tuple[float, ...] = PITCHES_DEG,
    yaws_deg: tuple[float, ...] = YAWS_DEG,
) -> AnchorSet:
    """Every (start, pitch, yaw) combination that stays within +-``extent_m`` for at least
    half of ``DENSE_Y``."""
    x0, p, w = np.meshgrid(
        np.linspace(-extent_m, extent_m, starts),
        np.radians(pitches_deg),
        np.radians(yaws_deg),
        indexing="ij",
    )
    raw = AnchorSet(x0.ravel(), p.ravel(), w.ravel())
    x, _ = raw.points(DENSE_Y)
    inside = ((x > -extent_m) & (x < extent_m)).mean(axis=1) >= KEEP_FRACTION
    return AnchorSet(raw.start_x[inside], raw.pitch[inside], raw.yaw[inside])
