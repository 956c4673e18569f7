"""The calibration benchmark's held-out sweep (``python benchmarks/calibration.py --sweep``):
every segment of ``calibration_sweep_data`` calibrated as the worker does, and the issue's
table: how many get a focal length, how wrong those are, how many are called ``calibrated``
while wrong (silent failures: focal off by more than 10 % or height by more than 0.3 m), the
mount's errors on the calibrated ones, and seconds per segment."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from benchmarks.calibration_sweep_data import sweep_segments
from geometry.gps_files import read_track
from mapping_service.workers.camera_calibration import calibrate_frames
from model.segment_data import decode_video

SILENT_FOCAL = 0.10
SILENT_HEIGHT_M = 0.3


def sweep_rows(estimator, root: Path, rz_min: float = 0.03) -> list[dict]:
    rows = []
    for group, folder in sweep_segments(root):
        truth = json.loads((folder / "calibration.json").read_text())
        f_true = truth["intrinsic"][0][0]
        frames, fps, _ = decode_video(folder / "video.mp4")
        start = time.perf_counter()
        cal, _ = calibrate_frames(frames, fps, estimator, rz_min, read_track(folder / "gps.csv"))
        seconds = time.perf_counter() - start
        focal_error = None if cal.fx is None else cal.fx / f_true - 1.0
        lo_hi = cal.focal_interval
        rows.append(
            {
                "segment": folder.name,
                "group": group.name,
                "preset": group.preset,
                "distorted": group.distortion,
                "verdict": str(cal.verdict),
                "reasons": list(cal.reasons),
                "focal_error": focal_error,
                "focal_in_interval": None if lo_hi is None else lo_hi[0] <= f_true <= lo_hi[1],
                "max_abs_rz": cal.max_abs_rz,
                "height_error": cal.camera_height_m.value - truth["camera_height_m"],
                "pitch_error": cal.pitch_deg.value - truth["pitch_deg"],
                "roll_error": cal.roll_deg.value - truth["roll_deg"],
                "seconds": seconds,
                "frames": len(frames),
            }
        )
    return rows


def silent(row: dict) -> bool:
    return row["verdict"] == "calibrated" and (
        abs(row["focal_error"]) > SILENT_FOCAL or abs(row["height_error"]) > SILENT_HEIGHT_M
    )


def _median(values) -> str:
    return f"{np.median(values):.3f}" if len(values) else "-"


def print_sweep(rows: list[dict]) -> None:
    given = [r for r in rows if r["focal_error"] is not None]
    calibrated = [r for r in rows if r["verdict"] == "calibrated"]
    errors = 100 * np.abs([r["focal_error"] for r in given]) if given else np.array([np.nan])
    n = len(rows)
    table = [
        ("segments given a focal length", f"{len(given)} of {n} ({100 * len(given) / n:.0f} %)"),
        (
            "verdict calibrated / low_confidence / none",
            f"{len(calibrated)} / {len(given) - len(calibrated)} / {n - len(given)}",
        ),
        (
            "focal error, median / p90 (all given one)",
            f"{np.median(errors):.1f} % / {np.percentile(errors, 90):.1f} %",
        ),
        (
            "true focal inside the stated 90 % interval",
            f"{sum(r['focal_in_interval'] for r in given)} of {len(given)}",
        ),
        ("silent failures (calibrated, focal > 10 % or height > 0.3 m off)",
         str(sum(silent(r) for r in rows))),
    ]  # fmt: skip
    for key, label, unit in (
        ("height_error", "camera height", "m"),
        ("pitch_error", "pitch", "deg"),
        ("roll_error", "roll", "deg"),
    ):
        cal, all_given = ([abs(r[key]) for r in rs] for rs in (calibrated, given))
        table.append(
            (f"{label} error, median: calibrated / given a focal", f"{_median(cal)} / "
             f"{_median(all_given)} {unit}")
        )  # fmt: skip
    table.append(("k1 on distorted cameras", "not estimated"))
    table.append(("seconds per segment, median", f"{np.median([r['seconds'] for r in rows]):.1f}"))
    print(f"Held-out sweep: {n} segments of 20 s (seeds 1100-1107, 4 presets, half distorted)")
    print("| measure | value |\n|---|---|")
    for label, value in table:
        print(f"| {label} | {value} |")
    print("\nBy group: given a focal length, calibrated, median |focal error| %")
    for name in dict.fromkeys(r["group"] for r in rows):
        g = [r for r in rows if r["group"] == name]
        e = [100 * abs(r["focal_error"]) for r in g if r["focal_error"] is not None]
        n_cal = sum(r["verdict"] == "calibrated" for r in g)
        med = f"{np.median(e):.1f}" if e else "-"
        print(f"  {name:<32} {len(e)}/{len(g)}  {n_cal}/{len(g)}  {med}")
