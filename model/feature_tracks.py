"""Sparse features tracked from one frame to another (OpenCV's corners and pyramidal
Lucas-Kanade), for the calibration's flow-based turn measurement (``calibration.turn_focal``).

Only tracks that come back to where they started (forward then backward, within
``ROUND_TRIP_PX``) are kept: the check drops features lost at occlusions, on moving traffic's
edges and in textureless sky, which would otherwise pull the flow model.
"""

from __future__ import annotations

import cv2
import numpy as np

MAX_CORNERS = 600
QUALITY = 0.002  # of the strongest corner's response
MIN_DISTANCE_PX = 6
WINDOW_PX = 15
LEVELS = 3
ROUND_TRIP_PX = 0.3


def track_features(target: np.ndarray, source: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions ``(N, 2)`` of the same features in ``target`` and ``source`` (both
    ``(H, W, 3) uint8`` RGB); N may be 0."""
    a = cv2.cvtColor(target, cv2.COLOR_RGB2GRAY)
    b = cv2.cvtColor(source, cv2.COLOR_RGB2GRAY)
    corners = cv2.goodFeaturesToTrack(a, MAX_CORNERS, QUALITY, MIN_DISTANCE_PX)
    if corners is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    lk = {"winSize": (WINDOW_PX, WINDOW_PX), "maxLevel": LEVELS}
    ahead, ok_ahead, _ = cv2.calcOpticalFlowPyrLK(a, b, corners, None, **lk)
    back, ok_back, _ = cv2.calcOpticalFlowPyrLK(b, a, ahead, None, **lk)
    round_trip = np.linalg.norm(back - corners, axis=2)[:, 0]
    keep = (ok_ahead[:, 0] == 1) & (ok_back[:, 0] == 1) & (round_trip < ROUND_TRIP_PX)
    # cv2 reports corner positions with pixel centres at integers; this project's at +0.5.
    return corners[keep, 0].astype(float) + 0.5, ahead[keep, 0].astype(float) + 0.5
