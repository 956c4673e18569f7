"""The learning curves of a lane-training run, from its log (``<out>.log.jsonl``, one JSON
object a step, as ``lanemap train lanes`` writes it): the total loss and the x and z errors
of the positives, as running medians over 200 steps, against the samples seen. Drawn with
OpenCV into a PNG (no plotting library needed), and the last medians printed.

    python benchmarks/training_curve.py RUN.pt.log.jsonl --out docs/lane-training.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

SIZE = (960, 420)  # px
MARGIN = 60
CURVES = (("loss", (40, 40, 200)), ("x", (200, 90, 30)), ("z", (40, 160, 40)))
WINDOW = 200


def running_median(values: np.ndarray, window: int) -> np.ndarray:
    return np.array([np.median(values[max(0, i - window + 1) : i + 1]) for i in range(len(values))])


def draw(log: list[dict], batch: int, out: Path) -> dict[str, float]:
    w, h = SIZE
    img = np.full((h, w, 3), 255, np.uint8)
    samples = np.array([r["step"] for r in log], float) * batch
    x0, x1, y0, y1 = MARGIN, w - 20, h - MARGIN, 30
    cv2.rectangle(img, (x0, y1), (x1, y0), (0, 0, 0), 1)
    series = {k: running_median(np.array([r[k] for r in log], float), WINDOW) for k, _ in CURVES}
    top = max(float(np.percentile(s, 99)) for s in series.values()) * 1.05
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="the run's .log.jsonl")
    parser.add_argument("--out", default="docs/lane-training.png")
    parser.add_argument("--batch", type=int, default=6, help="samples per step (6, tiny)")
    args = parser.parse_args()
    log = [json.loads(line) for line in Path(args.log).read_text().splitlines() if line.strip()]
    last = draw(log, args.batch, Path(args.out))
    print(f"{len(log)} steps, {log[-1]['step'] * args.batch} samples; running medians over the "
          "last 200 steps: " + ", ".join(f"{k} {v:.3f}" for k, v in last.items()))  # fmt: skip
    print(f"curves in {args.out}")


if __name__ == "__main__":
    main()
