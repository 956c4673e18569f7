"""Draws docs/sample-frame.png: a simulated frame with its ground-truth 3-D lanes projected on
it, beside the frame's metric depth map. Run: python docs/sample_frame.py"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from model.inference import read_frames
from sim.recorder import SimulationRequest, simulate

COLOURS = {
    1: (255, 255, 255),
    2: (200, 200, 200),
    10: (0, 200, 255),
    20: (255, 80, 80),
    21: (80, 255, 80),
}  # BGR by OpenLane category


def main(out: Path = Path(__file__).parent / "sample-frame.png") -> None:
    with tempfile.TemporaryDirectory() as tmp:
        req = SimulationRequest(out=Path(tmp), preset="hills", seed=4, frames=31, depth=True)
        folder = simulate(req)[0]
        frames, _ = read_frames(folder / "video.mp4")
        k = 30
        lanes = json.loads((folder / "lanes" / f"{k:06d}.json").read_text())
        depth = np.load(folder / "depth" / f"{k:06d}.npz")["depth"].astype(np.float32)
    image = np.ascontiguousarray(frames[k][:, :, ::-1])
    for lane in lanes["lane_lines"]:
        uv = np.round(np.array(lane["uv"]).T).astype(np.int32)
        cv2.polylines(
            image, [uv], False, COLOURS.get(lane["category"], (255, 0, 255)), 1, cv2.LINE_AA
        )
    valid = depth > 0
    inv = np.zeros_like(depth)
    inv[valid] = 1.0 / depth[valid]
    scaled = np.clip(inv / np.percentile(inv[valid], 99), 0, 1)
    coloured = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_MAGMA)
    coloured[~valid] = 0
    cv2.imwrite(str(out), np.concatenate([image, coloured], axis=1))
    print(out)


if __name__ == "__main__":
    main()
