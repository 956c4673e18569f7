"""Lanes carried on towards the car, as far as the camera sees the road.

The network's visibility seldom reaches its first sample (5 m ahead; the simulator's bonnets
hide the road there on many of its cameras), so its lanes start 10 m ahead even where the
frame shows the road from 4 m: on TuSimple's frames a quarter of every lane's labelled rows
lay below the network's lanes. A painted line does not stop where the network first sees it:
each lane's first ``FIT_M`` is continued straight (x and z linear in the distance ahead)
towards the car, every ``STEP_M``, down to ``NEAR_M`` or until it leaves the frame.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from geometry.camera import PinholeCamera, project_with, projection_image_from_ego
from model.lane_decode import DetectedLane

NEAR_M = 3.0  # the OpenLane metric's first sample
FIT_M = 10.0
STEP_M = 1.0
MIN_DEPTH_M = 0.5


def extended_to_frame(
    lanes: list[DetectedLane], K: np.ndarray, T_cam_from_ego: np.ndarray, width: int, height: int
) -> list[DetectedLane]:
    """Every lane continued towards the car while it stays inside the ``width`` x ``height``
    frame of the camera ``K`` at ``T_cam_from_ego``."""
    P = projection_image_from_ego(K, T_cam_from_ego)
    frame = PinholeCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height)
    out = []
    for lane in lanes:
        pts = lane.points
        if len(pts) < 2:
            out.append(lane)
            continue
        ys = np.arange(pts[0, 1] - STEP_M, NEAR_M - 1e-9, -STEP_M)  # nearest last
        if not len(ys):
            out.append(lane)
            continue
        first = pts[pts[:, 1] <= pts[0, 1] + FIT_M]
        first = first if len(first) >= 2 else pts[:2]
        (ax, bx), (az, bz) = (np.polyfit(first[:, 1], first[:, c], 1) for c in (0, 2))
        ahead = np.stack([ax * ys + bx, ys, az * ys + bz], 1)
        uv, depth = project_with(P, ahead)
        inside = (depth > MIN_DEPTH_M) & frame.in_image(uv)
        n = len(ys) if inside.all() else int(np.argmin(inside))  # up to the first outside
        out.append(replace(lane, points=np.concatenate([ahead[:n][::-1], pts])))
    return out
