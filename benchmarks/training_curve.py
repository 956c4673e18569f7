"""The learning curves of a lane-training run, from its log (``<out>.log.jsonl``, one JSON
object a step, as ``lanemap train lanes`` writes it): the total loss and the x and z errors
of the positives, as running medians over 200 steps, against the samples seen; with
``--heldout``, each given checkpoint of the run scored on held-out segments (the first
``--segments`` of benchmarks/lanes.py's, every 20th frame, true cameras, the network alone):
its F1 (as a fraction) and x error near (m) as points at the samples it had seen. Drawn with
OpenCV into a PNG (no plotting library needed), and the numbers printed.

    python benchmarks/training_curve.py RUN.pt.log.jsonl --out docs/lane-training.png
        [--heldout snap_1.pt --heldout snap_2.pt ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SIZE = (960, 420)  # px
MARGIN = 60
CURVES = (("loss", (40, 40, 200)), ("x", (200, 90, 30)), ("z", (40, 160, 40)))
WINDOW = 200


def running_median(values: np.ndarray, window: int) -> np.ndarray:
    return np.array([np.median(values[max(0, i - window + 1) : i + 1]) for i in range(len(values))])


def curves(log: list[dict]) -> tuple[dict[str, np.ndarray], float]:
    """The running medians, and the top of the chart's scale."""
    series = {k: running_median(np.array([r[k] for r in log], float), WINDOW) for k, _ in CURVES}
    return series, max(float(np.percentile(s, 99)) for s in series.values()) * 1.05


def draw(log: list[dict], batch: int, out: Path) -> dict[str, float]:
    w, h = SIZE
    img = np.full((h, w, 3), 255, np.uint8)
    samples = np.array([r["step"] for r in log], float) * batch
    x0, x1, y0, y1 = MARGIN, w - 20, h - MARGIN, 30
    cv2.rectangle(img, (x0, y1), (x1, y0), (0, 0, 0), 1)
    series, top = curves(log)
    for k, colour in CURVES:
        s = series[k]
        u = x0 + (samples - samples[0]) / max(samples[-1] - samples[0], 1) * (x1 - x0)
        v = y0 - np.clip(s / top, 0, 1) * (y0 - y1)
        pts = np.stack([u, v], 1).round().astype(np.int32)[:, None]
        cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        cv2.putText(img, f"{k} {s[-1]:.3f}", (x0 + 10 + 150 * [c for c, _ in CURVES].index(k), 22),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.55, colour, 1, cv2.LINE_AA)  # fmt: skip
    for frac in (0.0, 0.5, 1.0):
        u = int(x0 + frac * (x1 - x0))
        label = f"{samples[0] + frac * (samples[-1] - samples[0]):.0f}"
        cv2.putText(img, label, (u - 20, y0 + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, "samples seen", (w // 2 - 50, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                (0, 0, 0), 1)  # fmt: skip
    cv2.putText(img, f"0 - {top:.2f}", (5, y1 + 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), img)
    return {k: float(series[k][-1]) for k, _ in CURVES}


def held_out(paths: list[str], segments: int) -> list[tuple[int, float, float]]:
    """(step, F1, x near) of each checkpoint on the held-out segments."""
    from benchmarks.lanes import DATA, held_out_segments
    from geometry.camera_file import camera_from_json
    from model.inference import NetworkLaneDetector, read_frames
    from model.lane_trainer import load_run
    from model.openlane_files import read_ground_truth
    from model.openlane_metric import Lane, aggregate, score_frame

    folders = held_out_segments(DATA, 24, 200)[:: max(1, 24 // segments)][:segments]
    clips = []
    for folder in folders:
        frames, _ = read_frames(folder / "video.mp4")
        cam = camera_from_json(json.loads((folder / "calibration.json").read_text()))
        for i in range(0, len(frames), 20):
            clips.append((frames[i], cam, read_ground_truth(folder / "lanes" / f"{i:06d}.json")[1]))
    out = []
    for path in paths:
        det = NetworkLaneDetector(Path(path), refine=False)
        scores = []
        for image, cam, gt in clips:
            found = det.detect(image, cam.K, cam.T_cam_from_ego)
            scores.append(score_frame(gt, [Lane(d.points, d.category) for d in found]))
        s = aggregate(scores)
        out.append((load_run(Path(path)).step, s.f1, s.x_error_near))
    return sorted(out)


def draw_held_out(out: Path, log: list[dict], batch: int, points) -> None:
    img = cv2.imread(str(out))
    w, h = SIZE
    x0, x1, y0, y1 = MARGIN, w - 20, h - MARGIN, 30
    _, top = curves(log)
    first, last = log[0]["step"] * batch, log[-1]["step"] * batch
    for step, f1, x in points:
        u = int(x0 + (step * batch - first) / max(last - first, 1) * (x1 - x0))
        for value, colour in ((f1, (160, 40, 160)), (x, (0, 140, 255))):
            v = int(y0 - min(value / top, 1.0) * (y0 - y1))
            cv2.circle(img, (u, v), 5, colour, -1, cv2.LINE_AA)
    for i, (label, colour) in enumerate((("held-out F1", (160, 40, 160)),
                                         ("held-out x near", (0, 140, 255)))):  # fmt: skip
        cv2.putText(img, label, (x0 + 470 + 160 * i, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    colour, 1, cv2.LINE_AA)  # fmt: skip
    cv2.imwrite(str(out), img)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="the run's .log.jsonl")
    parser.add_argument("--out", default="docs/lane-training.png")
    parser.add_argument("--batch", type=int, default=6, help="samples per step (6, tiny)")
    parser.add_argument("--heldout", action="append", default=[], help="a checkpoint of the run")
    parser.add_argument("--segments", type=int, default=8, help="held-out segments (8)")
    args = parser.parse_args()
    log = [json.loads(line) for line in Path(args.log).read_text().splitlines() if line.strip()]
    last = draw(log, args.batch, Path(args.out))
    print(f"{len(log)} steps, {log[-1]['step'] * args.batch} samples; running medians over the "
          "last 200 steps: " + ", ".join(f"{k} {v:.3f}" for k, v in last.items()))  # fmt: skip
    if args.heldout:
        points = held_out(args.heldout, args.segments)
        draw_held_out(Path(args.out), log, args.batch, points)
        for step, f1, x in points:
            print(f"step {step} ({step * args.batch} samples): held-out F1 {100 * f1:.1f}, "
                  f"x near {x:.3f} m")  # fmt: skip
    print(f"curves in {args.out}")


if __name__ == "__main__":
    main()
