"""docs/lane-tracking.png: one traversal of the map-quality street, detected with its true
camera at its true poses (``benchmarks/map_quality_diagnosis.py --redetect``'s data), seen
from above over 120 m: each detected frame's lanes as detected (above) and as followed through
the frames (``fusion.lane_tracking``, right), over the world's true lines.

    python docs/lane_tracking.py   # after python benchmarks/map_quality.py has recorded
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.map_quality import world_truth
from benchmarks.map_quality_diagnosis import redetected, tracked
from benchmarks.map_quality_world import traversals
from fusion.lane_tracking import TrackingConfig
from geometry.polyline import arc_length

PX_PER_M, SPAN_M, WIDTH_M = 7.0, 120.0, 24.0
TRUE, DETECTED, TRACKED = (0, 0, 0), (200, 110, 30), (40, 150, 40)
NEAR_M = TrackingConfig().near_m


def panel(lanes, truth, origin, axes, colour, title: str) -> np.ndarray:
    w, h = int(SPAN_M * PX_PER_M), int(WIDTH_M * PX_PER_M)
    img = np.full((h + 30, w, 3), 255, np.uint8)

    def draw(points, col, thick):
        local = (points[:, :2] - origin) @ axes.T  # along, left
        px = np.stack([local[:, 0] * PX_PER_M + w / 2, h / 2 - local[:, 1] * PX_PER_M + 30], 1)
        cv2.polylines(img, [px.round().astype(np.int32)], False, col, thick, cv2.LINE_AA)

    for line in truth:
        draw(line, TRUE, 3)
    for lane in lanes:
        draw(lane.points, colour, 1)
    cv2.putText(img, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, TRUE, 1, cv2.LINE_AA)
    return img


def main() -> int:
    folder = traversals()[0]
    truth, _, _, _ = world_truth(folder)
    (raw,) = redetected([folder])
    smooth = tracked(raw)
    mid = raw.path[len(raw.path) // 2, :2]
    ahead = raw.path[len(raw.path) // 2 + 20, :2] - mid
    ahead /= np.linalg.norm(ahead)
    axes = np.array([ahead, [-ahead[1], ahead[0]]])
    n_frames = len({ln.frame_index for ln in raw.lanes})
    near = [replace(ln, points=ln.points[arc_length(ln.points[:, :2]) <= NEAR_M])
            for ln in raw.lanes]  # fmt: skip
    title = f"as detected ({len(raw.lanes)} lanes in {n_frames} frames), true lines black"
    left = panel(near, truth, mid, axes, DETECTED, title)
    right = panel(smooth.lanes, truth, mid, axes, TRACKED,
                  f"tracked ({len(smooth.lanes)} kept)")  # fmt: skip
    out = Path(__file__).parent / "lane-tracking.png"
    cv2.imwrite(str(out), np.vstack([left, np.full((6, left.shape[1], 3), 200, np.uint8), right]))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
