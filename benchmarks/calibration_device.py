"""A device's camera as it drives: one dashcam's segments calibrated one after another, each
pooling the focal pairs of the device's earlier segments as the calibration worker does
(``calibration_stage.POOLED_SEGMENTS``), printing the focal error, the 90 % interval and the
verdict against the number of segments, and drawing them.

    python benchmarks/calibration_device.py [--segments 8] [--plot docs/calibration-device.png]

Recorded once under ``--data``: one vehicle (its own dashcam, mount and receiver) driving
``--segments`` segments of 20 s of a country world (seed 1200, which no test, corpus or other
benchmark uses): country roads bend gently, so one segment alone says little.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import cv2
import numpy as np

from calibration.diagnostics import stored_observations
from geometry.gps_files import read_track
from mapping_service.workers.calibration_stage import POOLED_SEGMENTS
from mapping_service.workers.camera_calibration import calibrate_frames
from model.inference import NetworkCameraEstimator
from model.segment_data import decode_video
from sim.recorder import SimulationRequest, simulate

COMPLETE = ".complete"


def device_segments(root: Path, segments: int) -> list[Path]:
    out = root / "device"
    if not (out / COMPLETE).exists():
        simulate(SimulationRequest(out=out, preset="rural", seed=1200, segments=segments,
                                   vehicles=1, frames=200))  # fmt: skip
        (out / COMPLETE).touch()
    return sorted((out / "segments").iterdir())[:segments]


def draw(rows: list[dict], path: Path) -> None:
    """Focal error (dots) and its 90 % interval (bars) against segments driven."""
    w, h, m = 720, 360, 50
    img = np.full((h, w, 3), 255, np.uint8)
    span = max(5.0, max(max(abs(r["lo"]), abs(r["hi"])) for r in rows if r["lo"] is not None))
    x = lambda i: int(m + (w - 2 * m) * i / max(1, len(rows) - 1))  # noqa: E731
    y = lambda e: int(h / 2 - (h / 2 - m) * e / span)  # noqa: E731
    cv2.line(img, (m, y(0)), (w - m, y(0)), (160, 160, 160), 1)
    for i, r in enumerate(rows):
        if r["error"] is None:
            continue
        colour = (40, 160, 40) if r["verdict"] == "calibrated" else (30, 110, 230)
        cv2.line(img, (x(i), y(r["lo"])), (x(i), y(r["hi"])), colour, 2)
        cv2.circle(img, (x(i), y(r["error"])), 5, colour, -1)
        cv2.putText(img, str(i + 1), (x(i) - 5, h - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0,) * 3)
    title = f"focal error % (dot) and 90 % interval (bar) vs segments, +-{span:.0f} % shown"
    cv2.putText(img, title, (m, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(Path(__file__).parent / ".data" / "calibration"))
    parser.add_argument("--segments", type=int, default=8)
    parser.add_argument("--plot", default=None)
    args = parser.parse_args()
    estimator = NetworkCameraEstimator()
    rows, earlier = [], []
    for folder in device_segments(Path(args.data), args.segments):
        truth = json.loads((folder / "calibration.json").read_text())
        f_true = truth["intrinsic"][0][0]
        frames, fps, _ = decode_video(folder / "video.mp4")
        prior = earlier[-(POOLED_SEGMENTS - 1) :]
        cal, diag = calibrate_frames(frames, fps, estimator, 0.03, read_track(folder / "gps.csv"),
                                     prior=prior)  # fmt: skip
        own = stored_observations(diag.pairs_json(cal.width))  # as the worker keeps them
        if own is not None:
            earlier.append(own)
        rel = None if cal.fx is None else 100 * (cal.fx / f_true - 1)
        iv = cal.focal_interval
        rows.append({
            "segment": folder.name, "pooled": cal.pooled_segments, "verdict": str(cal.verdict),
            "error": rel, "lo": None if iv is None else 100 * (iv[0] / f_true - 1),
            "hi": None if iv is None else 100 * (iv[1] / f_true - 1),
            "height_error": cal.camera_height_m.value - truth["camera_height_m"],
        })  # fmt: skip
    print("| segments driven | pooled | verdict | focal error | 90 % interval | height error |")
    print("|---|---|---|---|---|---|")
    for i, r in enumerate(rows, 1):
        err = "-" if r["error"] is None else f"{r['error']:+.1f} %"
        iv = "-" if r["lo"] is None else f"{r['lo']:+.1f} to {r['hi']:+.1f} %"
        print(
            f"| {i} | {r['pooled']} | {r['verdict']} | {err} | {iv} | {r['height_error']:+.2f} m |"
        )
    if args.plot:
        draw(rows, Path(args.plot))


if __name__ == "__main__":
    main()
