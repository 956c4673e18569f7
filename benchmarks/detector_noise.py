"""The noise model of ``sim.detector_model`` fitted to a real lane detector: the shipped
network (with its second stage, as the lane worker runs it) on the calibration benchmark's
held-out segments with their true cameras, at the service's two detected frames a second.

    python benchmarks/detector_noise.py [--checkpoint LANES.pt] [--out PATH.json]

Per frame, each true lane (its visible part within the model's range ahead) is matched to the
detection nearest it (least total mean lateral distance, within OpenLane's 1.5 m); a matched
pair's lateral difference along the range is fitted by an offset and a slope. Printed and
written: the offsets' robust std and outlier share, their correlation between one line's
consecutive detected frames, the slopes' std, the jitter left per point, the share of true
lines missed; false lines a frame, how often one is there again in the next frame and how far
from the nearest true line it lies; the share of matches taken for a kerb where there is paint
or the other way round, and of the rest with another category.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks.* beside this file

import numpy as np  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

from benchmarks.lanes import DATA, held_out_segments  # noqa: E402
from geometry.camera_file import camera_from_json  # noqa: E402
from geometry.openlane import KERB_CATEGORIES, lane_to_ego  # noqa: E402
from geometry.polyline import resample_at_y  # noqa: E402
from model.inference import DEFAULT_LANES_CHECKPOINT, NetworkLaneDetector, read_frames  # noqa: E402
from sim.detector_model import DetectorNoise  # noqa: E402

OUT = Path(__file__).with_name("detector_noise.json")
MATCH_M = 1.5
FALSE_AT_M = 10.0  # where a false line's place is read (m ahead)
PERSIST_M = 0.75  # a false line in the next detected frame this close is the same one
MIN_SAMPLES = 5
DETECTED_FPS = 2.0  # the lane worker's rate


def _truth(path: Path) -> list[tuple[int, int, np.ndarray]]:
    """(track id, category, visible ego points) of each true lane of a frame."""
    data = json.loads(path.read_text())
    extrinsic = np.asarray(data["extrinsic"], dtype=float)
    out = []
    for ln in data["lane_lines"]:
        pts = lane_to_ego(np.asarray(ln["xyz"], dtype=float), extrinsic)
        out.append(
            (int(ln["track_id"]), int(ln["category"]), pts[np.asarray(ln["visibility"]) > 0])
        )
    return out


def _sampled(points: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """x at ``ys`` (nan outside the lane's own y range)."""
    if len(points) < 2 or np.ptp(points[:, 1]) < 1e-6:
        return np.full(len(ys), np.nan)
    r = resample_at_y(points, ys)
    return np.where(r.visible, r.x, np.nan)


def _family(category: int) -> bool:
    return category in KERB_CATEGORIES


def _x_at(x: np.ndarray, ys: np.ndarray, y: float) -> float:
    """x at the sample nearest ``y`` that the lane has."""
    ok = np.flatnonzero(np.isfinite(x))
    return float(x[ok[np.argmin(np.abs(ys[ok] - y))]])


def frame_matches(truth, detected, ys: np.ndarray):
    """Per matched (true, detected) pair: (track id, offset, slope, jitter, same category,
    same family (kerb or paint)); the true lines in range; and each unmatched detection's
    x at ``FALSE_AT_M`` ahead with its distance there to the nearest true line."""
    gx = [(tid, cat, _sampled(p, ys)) for tid, cat, p in truth]
    gx = [g for g in gx if np.isfinite(g[2]).sum() >= MIN_SAMPLES]
    dx = [(d.category, _sampled(d.points, ys)) for d in detected]
    dx = [d for d in dx if np.isfinite(d[1]).sum() >= 2]
    true_x = [_x_at(g, ys, FALSE_AT_M) for _, _, g in gx]

    def unmatched(js) -> list[tuple[float, float]]:
        out = []
        for j in js:
            x = _x_at(dx[j][1], ys, FALSE_AT_M)
            out.append((x, min((abs(x - t) for t in true_x), default=np.inf)))
        return out

    if not gx or not dx:
        return [], len(gx), unmatched(range(len(dx)))
    cost = np.full((len(gx), len(dx)), 1e6)
    for i, (_, _, g) in enumerate(gx):
        for j, (_, d) in enumerate(dx):
            both = np.isfinite(g) & np.isfinite(d)
            if both.sum() >= MIN_SAMPLES:
                cost[i, j] = np.mean(np.abs(d[both] - g[both]))
    pairs, used = [], set()
    for i, j in zip(*linear_sum_assignment(cost)):
        if cost[i, j] >= MATCH_M:
            continue
        (tid, cat, g), (dcat, d) = gx[i], dx[j]
        both = np.isfinite(g) & np.isfinite(d)
        y, r = ys[both] - ys[0], d[both] - g[both]
        slope, offset = np.polyfit(y, r, 1)
        jitter = float(np.std(r - (offset + slope * y)))
        pairs.append((tid, float(offset), float(slope), jitter, dcat == cat,
                      _family(dcat) == _family(cat)))  # fmt: skip
        used.add(j)
    return pairs, len(gx), unmatched(j for j in range(len(dx)) if j not in used)


def _persistence(false: dict[tuple[str, int], list[tuple[float, float]]]) -> float:
    """The share of false lines with a false line within ``PERSIST_M`` in the next frame."""
    kept = total = 0
    for (seg, f), now in false.items():
        nxt = false.get((seg, f + 1))
        if nxt is None:
            continue
        for x, _ in now:
            total += 1
            kept += any(abs(x - y) <= PERSIST_M for y, _ in nxt)
    return kept / total if total else 0.0


def fit(
    records: list[dict], frames: int, truths: int, false: dict, base: DetectorNoise
) -> DetectorNoise:
    a = np.array([r["offset"] for r in records])
    centre = np.median(a)
    sigma = 1.4826 * np.median(np.abs(a - centre))
    inlier = np.abs(a - centre) <= 3 * sigma
    # The offset's correlation between one line's consecutive detected frames (inliers).
    key = {
        (r["segment"], r["frame"], r["track"]): r["offset"] for r, ok in zip(records, inlier) if ok
    }
    now, nxt = [], []
    for (seg, f, tid), v in key.items():
        w = key.get((seg, f + 1, tid))
        if w is not None:
            now.append(v), nxt.append(w)
    rho = float(np.corrcoef(now, nxt)[0, 1]) if len(now) > 2 else 0.0
    b = np.array([r["slope"] for r in records])
    return DetectorNoise(
        lateral_sigma_m=round(float(sigma), 4),
        lateral_rho=round(max(rho, 0.0), 4),
        slope_sigma=round(float(1.4826 * np.median(np.abs(b - np.median(b)))), 5),
        point_sigma_m=round(float(np.median([r["jitter"] for r in records])), 4),
        outlier_rate=round(float(1 - inlier.mean()), 4),
        outlier_m=MATCH_M,
        miss_rate=round(1 - len(records) / max(truths, 1), 4),
        false_per_frame=round(sum(map(len, false.values())) / max(frames, 1), 4),
        false_persist=round(_persistence(false), 4),
        false_offset_m=round(
            float(np.median([d for v in false.values() for _, d in v if np.isfinite(d)] or [2.0])),
            4,
        ),
        family_error=round(1 - float(np.mean([r["same_family"] for r in records])), 4),
        category_error=round(
            1 - float(np.mean([r["same_category"] for r in records if r["same_family"]] or [1.0])),
            4,
        ),
        near_m=base.near_m,
        far_m=base.far_m,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=str(DEFAULT_LANES_CHECKPOINT))
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--segments", type=int, default=24)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    base = DetectorNoise()
    ys = np.arange(base.near_m, base.far_m + 0.5, 1.0)
    detector = NetworkLaneDetector(Path(args.checkpoint))
    records, frames, truths, false = [], 0, 0, {}
    for folder in held_out_segments(Path(args.data), args.segments, 200):
        video, fps = read_frames(folder / "video.mp4")
        camera = camera_from_json(json.loads((folder / "calibration.json").read_text()))
        step = max(1, round(fps / DETECTED_FPS))
        for k, i in enumerate(range(0, len(video), step)):
            found = detector.detect(video[i], camera.K, camera.T_cam_from_ego)
            pairs, n_true, n_false = frame_matches(  # n_false: (x, distance) of each
                _truth(folder / "lanes" / f"{i:06d}.json"), found, ys
            )
            frames, truths = frames + 1, truths + n_true
            false[(folder.name, k)] = n_false
            for tid, offset, slope, jitter, same, family in pairs:
                records.append(
                    {"segment": folder.name, "frame": k, "track": tid, "offset": offset,
                     "slope": slope, "jitter": jitter, "same_category": same,
                     "same_family": family}
                )  # fmt: skip
    model = fit(records, frames, truths, false, base)
    args.out.write_text(json.dumps({
        "model": model.to_json(),
        "measured": {"checkpoint": Path(args.checkpoint).name, "segments": args.segments,
                     "frames": frames, "true_lines": truths, "matches": len(records)},
    }, indent=1) + "\n")  # fmt: skip
    print(
        f"{len(records)} matches of {truths} true lines in {frames} frames ({args.segments} "
        f"held-out segments, true cameras, {DETECTED_FPS:g} frames/s)\n"
    )
    print("| noise model term | fitted |\n|---|---|")
    for k, v in model.to_json().items():
        print(f"| {k} | {v:g} |")
    print(f"\nwritten to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
