"""3D lane quality on held-out synthetic segments (the calibration benchmark's worlds: seeds
and cameras the lane network never saw), scored with the OpenLane metric, with the true camera
and with the camera ``lanemap calibrate`` fits to each segment.

    python benchmarks/lanes.py [--checkpoint tiny=LANES.pt --checkpoint tiny_no_bev=...]
        [--every 10] [--no-self-calibrated] [--mirror]

Prints one row per (checkpoint, second stage or not, camera): F1, category accuracy (%), x
and z errors near/far (m); segments whose calibration has no focal length are left out of the
self-calibrated rows (and counted). The second stage (``+refine``, ``model.lane_refine``) and
the lanes carried on to the frame's bottom (``+extend``, ``model.lane_extension``; the
service does both, in that order) are scored on the same detections.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

# Run as a script, this file's folder comes first on the path, and benchmarks/calibration.py
# would hide the ``calibration`` package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np  # noqa: E402

from geometry.camera_file import Camera, camera_from_json  # noqa: E402
from geometry.gps_files import read_track  # noqa: E402
from mapping_service.workers.camera_calibration import calibrate_frames  # noqa: E402
from model.inference import (  # noqa: E402
    DEFAULT_LANES_CHECKPOINT,
    NetworkCameraEstimator,
    NetworkLaneDetector,
    read_frames,
)
from model.lane_extension import extended_to_frame  # noqa: E402
from model.lane_refine import refine_lanes  # noqa: E402
from model.openlane_files import read_ground_truth  # noqa: E402
from model.openlane_metric import Lane, aggregate, score_frame  # noqa: E402

DATA = Path(__file__).parent / ".data" / "calibration"


def held_out_segments(root: Path, segments: int, frames: int) -> list[Path]:
    """The calibration benchmark's segments, recorded by it first if they are missing."""
    spec = importlib.util.spec_from_file_location(
        "calibration_benchmark", Path(__file__).with_name("calibration.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.ensure_segments(root, segments, frames)


def cameras(folder: Path, frames: np.ndarray, fps: float, estimator) -> dict[str, Camera]:
    truth = json.loads((folder / "calibration.json").read_text())
    out = {"true": camera_from_json(truth)}
    if estimator is not None:
        cal, _ = calibrate_frames(frames, fps, estimator, 0.03, read_track(folder / "gps.csv"))
        if cal.fx is not None:
            out["self-calibrated"] = camera_from_json(cal.to_json())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--checkpoint", action="append", help="NAME=PATH, repeatable (default: the shipped tiny)"
    )
    parser.add_argument("--data", default=str(DATA))
    parser.add_argument("--segments", type=int, default=24, help="as benchmarks/calibration.py")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--every", type=int, default=10, help="score every n-th frame")
    parser.add_argument("--no-self-calibrated", action="store_true")
    parser.add_argument(
        "--mirror", action="store_true", help="average each frame with its mirror (slower)"
    )
    args = parser.parse_args()
    detectors = {}
    for item in args.checkpoint or [f"tiny={DEFAULT_LANES_CHECKPOINT}"]:
        name, _, path = item.partition("=")
        detectors[name] = NetworkLaneDetector(
            Path(path), refine=False, extend=False, mirror=args.mirror
        )
    estimator = None if args.no_self_calibrated else NetworkCameraEstimator()
    scores: dict[tuple[str, str], list] = {}
    uncalibrated = 0
    folders = held_out_segments(Path(args.data), args.segments, args.frames)
    for folder in folders:
        frames, fps = read_frames(folder / "video.mp4")
        cams = cameras(folder, frames, fps, estimator)
        uncalibrated += estimator is not None and "self-calibrated" not in cams
        for i in range(0, len(frames), args.every):
            _, gt = read_ground_truth(folder / "lanes" / f"{i:06d}.json")
            for name, det in detectors.items():
                for cam, camera in cams.items():
                    K, T = camera.K, camera.T_cam_from_ego
                    found = det.detect(frames[i], K, T)
                    refined = refine_lanes(frames[i], K, T, found)
                    h, w = frames[i].shape[:2]
                    for stage, lanes in (
                        ("", found),
                        (" +extend", extended_to_frame(found, K, T, w, h)),
                        (" +refine", refined),
                        (" +refine +extend", extended_to_frame(refined, K, T, w, h)),
                    ):
                        pred = [Lane(d.points, d.category) for d in lanes]
                        scores.setdefault((name + stage, cam), []).append(score_frame(gt, pred))
    mirrored = ", each averaged with its mirror" if args.mirror else ""
    print(f"3D lanes on {len(folders)} held-out segments, every {args.every}th frame{mirrored}")
    if estimator is not None:
        print(f"({uncalibrated} segments never turned enough for a focal length: true camera only)")
    header = f"{'network':<28} {'camera':<16} {'F1':>6} {'cat':>6}"
    print(f"{header} {'x near':>7} {'x far':>7} {'z near':>7} {'z far':>7}")
    for (name, cam), frame_scores in scores.items():
        s = aggregate(frame_scores)
        print(
            f"{name:<28} {cam:<16} {100 * s.f1:6.1f} {100 * s.category_accuracy:6.1f} "
            f"{s.x_error_near:7.3f} {s.x_error_far:7.3f} {s.z_error_near:7.3f} {s.z_error_far:7.3f}"
        )


if __name__ == "__main__":
    main()
