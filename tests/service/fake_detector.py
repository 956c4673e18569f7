"""The one test double the project allows: a lane detector behind ``model.inference``'s
protocol, for tests that must not depend on a trained network. It "sees" two lane lines
1.8 m either side of the camera, 3 to 30 m ahead, on flat ground; ``LANEMAP_FAKE_DETECT_S``
makes each call take that long (for the test that kills a worker in the middle)."""

from __future__ import annotations

import os
import time

import numpy as np

from model.inference import DetectedLane

LANE_X_M = (-1.8, 1.8)


class FakeLaneDetector:
    def __init__(self):
        self.delay_s = float(os.environ.get("LANEMAP_FAKE_DETECT_S", "0"))
        self.calls = 0

    def detect(self, image: np.ndarray, K: np.ndarray, T_cam_from_ego: np.ndarray):
        assert image.ndim == 3 and K.shape == (3, 3) and T_cam_from_ego.shape == (4, 4)
        self.calls += 1
        if self.delay_s:
            time.sleep(self.delay_s)
        y = np.linspace(3.0, 30.0, 10)
        return [
            DetectedLane(np.stack([np.full_like(y, x), y, np.zeros_like(y)], 1), 1, 0.9)
            for x in LANE_X_M
        ]
