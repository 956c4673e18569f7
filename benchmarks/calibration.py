"""Self-calibration accuracy and speed on synthetic segments the networks never saw.

Records (once, cached under --data) segments of several presets with seeds and cameras apart
from the training set's, then calibrates each with the depth/pose checkpoint and prints:
- a table like the paper's Table III: per r_z_min, median and 90th-percentile focal error,
  pairs used, and failures (no focal length, or off by more than 20 %); r_z is the GPS turn
  and each pair's focal length the one at which the tracked features turned as far
  (``calibration.turn_focal``);
- per-pair (that, and the intrinsics head's, over the pairs turning 0.03 rad or more) versus
  per-segment focal error; depth
  AbsRel and delta<1.25 at metric scale (no median scaling: the network's own metres, and
  those scaled by the segment's GPS distance over the network's translation, as calibration
  uses them); camera height, pitch, roll and yaw-offset errors; seconds per segment, and the time to
  calibrate one 60 s segment at 10 fps (every pair, no subsampling; median of --long-runs).

    python benchmarks/calibration.py [--checkpoint PATH] [--segments 24] [--frames 200]
    python benchmarks/calibration.py --checkpoint RUN.pt --depth-only
    python benchmarks/calibration.py --sweep [--json]   # the 40-segment held-out sweep
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

# Run as a script, this file's folder comes first on the path and its own name would hide the
# ``calibration`` package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # for ``benchmarks.calibration_sweep``

import numpy as np

from benchmarks.calibration_sweep import print_sweep, sweep_rows
from calibration.focal_fit import FocalObservations, fit_focal, turn_threshold
from geometry.gps_files import read_track
from mapping_service.workers.camera_calibration import calibrate_frames
from model.inference import NetworkCameraEstimator
from model.segment_data import decode_video
from sim.recorder import SimulationRequest, simulate

# Unseen worlds (seeds 900+) weighted towards towns: a focal length needs turns of
# r_z >= 0.03 rad per 0.1 s, which town corners give, country bends sometimes and motorways
# never; segments that never turn that much are counted, not hidden.
MIX = (("urban", 12), ("rural", 6), ("hills", 3), ("highway", 3))
RZ_MINS = (0.0, 0.01, 0.02, 0.03)
VERDICTS = ("calibrated", "low_confidence", "insufficient_rotation")
COMPLETE = ".complete"


def ensure_segments(root: Path, segments: int, frames: int) -> list[Path]:
    total = sum(n for _, n in MIX)
    folders = []
    for i, (preset, n) in enumerate(MIX):
        per = max(1, round(n * segments / total))
        out = root / preset
        if not (out / COMPLETE).exists():  # recorded in full (an interrupted run is redone)
            simulate(
                SimulationRequest(
                    out=out,
                    preset=preset,
                    seed=900 + i,
                    segments=per,
                    vehicles=per,
                    frames=frames,
                    depth=True,
                )
            )
            (out / COMPLETE).touch()
        folders += sorted((out / "segments").iterdir())[:per]
    return folders


def long_segment(root: Path, frames: int) -> Path:
    out = root / "long"
    if not (out / COMPLETE).exists():
        simulate(SimulationRequest(out=out, preset="urban", seed=950, frames=frames))
        (out / COMPLETE).touch()
    return next((out / "segments").iterdir())


def depth_errors(
    estimator, frames, folder: Path, scale: float = 1.0, count: int = 5, median: bool = False
) -> tuple[float, float]:
    """AbsRel and delta<1.25 over ``count`` frames at the network's metres times ``scale``
    (or, with ``median``, each frame scaled to the true median: the error of its shape)."""
    rel, delta = [], []
    for k in np.linspace(0, len(frames) - 1, count).astype(int):
        gt = np.load(folder / "depth" / f"{k:06d}.npz")["depth"].astype(np.float32)
        pred = estimator.depth(frames[k]) * scale
        ok = (gt > 0.1) & (gt < 80.0)
        if not ok.any():  # nothing but sky within range
            continue
        if median:
            pred = pred * np.median(gt[ok]) / np.median(pred[ok])
        rel.append(np.abs(pred[ok] - gt[ok]) / gt[ok])
        ratio = np.maximum(pred[ok] / gt[ok], gt[ok] / pred[ok])
        delta.append(ratio < 1.25)
    return float(np.mean(np.concatenate(rel))), float(np.mean(np.concatenate(delta)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--data", default=str(Path(__file__).parent / ".data" / "calibration"))
    parser.add_argument("--segments", type=int, default=24)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--long-frames", type=int, default=600, help="the timed long segment")
    parser.add_argument("--long-runs", type=int, default=3, help="its timings (median printed)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--depth-only", action="store_true", help="only the depth errors (e.g. of a run's epochs)"
    )
    parser.add_argument("--sweep", action="store_true", help="the held-out sweep's table")
    args = parser.parse_args()

    estimator = NetworkCameraEstimator(args.checkpoint)
    if args.sweep:
        rows = sweep_rows(estimator, Path(args.data))
        print(json.dumps(rows)) if args.json else print_sweep(rows)
        return
    if args.depth_only:
        folders = ensure_segments(Path(args.data), args.segments, args.frames)
        for median in (False, True):
            errors = [
                depth_errors(estimator, decode_video(f / "video.mp4")[0], f, median=median)
                for f in folders
            ]
            absrel, d125 = np.median(errors, axis=0)
            what = "median-scaled per frame" if median else "the network's metres"
            print(f"depth AbsRel / delta<1.25, {what} (median of {len(errors)} segments)", end="")
            print(f" {absrel:.3f} / {d125:.3f}")
        return
    rows = []
    for folder in ensure_segments(Path(args.data), args.segments, args.frames):
        truth = json.loads((folder / "calibration.json").read_text())
        K = np.array(truth["intrinsic"])
        f_true = K[0, 0]
        frames, fps, _ = decode_video(folder / "video.mp4")
        track = read_track(folder / "gps.csv")
        start = time.perf_counter()
        cal, diag = calibrate_frames(frames, fps, estimator, 0.03, track)
        seconds = time.perf_counter() - start
        fits = {
            r: fit_focal(FocalObservations(diag.f_hat, diag.rz, truth["width"], diag.span_s), r)
            for r in RZ_MINS
        }
        # the focal pairs turning at least 0.03 rad per 0.1 s (``turn_threshold``), and the
        # pose net's 0.1 s pairs turning 0.03 rad
        turning = (np.abs(diag.rz) >= turn_threshold(0.03, diag.span_s)) & np.isfinite(diag.f_hat)
        head_turning = np.abs(diag.head_rz) >= 0.03
        absrel, d125 = depth_errors(estimator, frames, folder)
        absrel_gps, d125_gps = depth_errors(estimator, frames, folder, diag.gps_scale or 1.0)
        rows.append(
            {
                "segment": folder.name,
                "f_true": f_true,
                "seconds": seconds,
                "fits": {
                    r: (None if f.focal is None else f.focal, f.frames_used)
                    for r, f in fits.items()
                },
                "per_pair_error": float(np.nanmedian(np.abs(diag.f_hat[turning] - f_true) / f_true))
                if turning.any()
                else np.nan,
                "head_error": float(np.median(np.abs(diag.f_head[head_turning] - f_true) / f_true))
                if head_turning.any()
                else np.nan,
                "absrel": absrel,
                "delta125": d125,
                "absrel_gps": absrel_gps,
                "delta125_gps": d125_gps,
                "height_error": abs(cal.camera_height_m.value - truth["camera_height_m"]),
                "pitch_error": abs(cal.pitch_deg.value - truth["pitch_deg"]),
                "roll_error": abs(cal.roll_deg.value - truth["roll_deg"]),
                "yaw_error": abs(cal.yaw_deg.value - truth["yaw_deg"]),
                "calibrated": cal.fx is not None,
                "verdict": str(cal.verdict),
                "road_from_flow": diag.road_from_flow,
                "pp_error_head": float(np.hypot(*np.subtract(diag.head_principal_point, K[:2, 2]))),
                "pp_error_centre": float(np.hypot(*np.subtract((cal.cx, cal.cy), K[:2, 2]))),
            }
        )
    folder = long_segment(Path(args.data), args.long_frames)
    frames, fps, _ = decode_video(folder / "video.mp4")
    track, times = read_track(folder / "gps.csv"), []
    for _ in range(args.long_runs):  # shared cores: one timing alone varies by a third
        start = time.perf_counter()
        calibrate_frames(frames, fps, estimator, 0.03, track)
        times.append(time.perf_counter() - start)
    long_seconds = float(np.median(times))
    if args.json:
        print(json.dumps({"segments": rows, "long_segment_seconds": long_seconds}))
        return
    print(f"Focal length on {len(rows)} unseen segments (errors in %)")
    print("(no focal: the segment never turned r_z_min; off: a focal more than 20 % wrong)")
    header = f"{'r_z_min':>8} {'median':>8} {'p90':>8} {'pairs used':>11} {'no focal':>9}"
    print(f"{header} {'off':>5}")
    for r in RZ_MINS:
        errs, used, missing, off = [], [], 0, 0
        for row in rows:
            f, n = row["fits"][r]
            used.append(n)
            if f is None:
                missing += 1
                continue
            errs.append(100 * abs(f - row["f_true"]) / row["f_true"])
            off += errs[-1] > 20.0
        med, p90 = (np.median(errs), np.percentile(errs, 90)) if errs else (np.nan, np.nan)
        print(f"{r:8.2f} {med:8.1f} {p90:8.1f} {np.mean(used):11.1f} {missing:9d} {off:5d}")

    def median(key: str, only_calibrated: bool = False) -> float:
        values = [row[key] for row in rows if row["calibrated"] or not only_calibrated]
        return float(np.nanmedian(values)) if values else float("nan")

    seg = [
        abs(row["fits"][0.03][0] - row["f_true"]) / row["f_true"]
        for row in rows
        if row["fits"][0.03][0] is not None
    ]
    calibrated = sum(row["calibrated"] for row in rows)
    from_flow = sum(row["road_from_flow"] for row in rows)
    print(f"\nper-pair focal error, head (median)  {100 * median('head_error'):.1f} %")
    print(f"per-pair focal error, turn (median)  {100 * median('per_pair_error'):.1f} %")
    p90 = np.percentile(seg, 90) if seg else np.nan
    print(
        f"per-segment focal error (median, p90 of the {len(seg)} segments given one)  "
        f"{100 * np.median(seg) if seg else np.nan:.1f} % / {100 * p90:.1f} %"
    )
    verdicts = [row["verdict"] for row in rows]
    print(
        "verdicts calibrated / low_confidence / insufficient_rotation  "
        + " / ".join(str(verdicts.count(v)) for v in VERDICTS)
    )
    print(f"depth AbsRel / delta<1.25, network  {median('absrel'):.3f} / {median('delta125'):.3f}")
    gps_depth = f"{median('absrel_gps'):.3f} / {median('delta125_gps'):.3f}"
    print(f"  the same, scaled by GPS distance   {gps_depth}")
    print(
        f"principal point error, head / image centre  {median('pp_error_head'):.1f} / "
        f"{median('pp_error_centre'):.1f} px"
    )
    print(f"road plane from the road's flow in {from_flow} of {len(rows)} segments")
    print(f"mounting errors (median): the {calibrated} segments with a focal length / all")
    for key, label, unit in (
        ("height_error", "camera height", "m"),
        ("pitch_error", "pitch", "deg"),
        ("roll_error", "roll", "deg"),
        ("yaw_error", "yaw offset", "deg"),
    ):
        print(f"  {label:<14} {median(key, True):7.3f} / {median(key):.3f} {unit}")
    print(
        f"seconds per segment (median)        {median('seconds'):.1f} "
        f"({args.frames} frames at 10 fps, every pair)"
    )
    print(
        f"one {len(frames) / fps:.0f} s segment at {fps:.0f} fps          {long_seconds:.1f} s"
        f" (median of {len(times)})"
    )


if __name__ == "__main__":
    main()
