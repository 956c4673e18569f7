"""The lane network on real footage (``../shared/data``; evaluation only, never training):

- OpenLane: the OpenLane metric on the two real Waymo frames of ``openlane-example`` with
  their true cameras (from the annotations);
- TuSimple: TuSimple's protocol (accuracy, FP, FN: a point matches within 20 px at 1280 px
  width, 8 px at these 512 px, widened by the lane's slant; a lane matches when 85 % of its
  points do) on the ten frames of ``tusimple-sample``, with a NOMINAL camera, since none is
  known: a horizontal field of view of 55 degrees, the principal point at the centre, 1.6 m
  above the road, level; and the same focal length with each frame's pitch and yaw from its
  road's vanishing point (``calibration.vanishing_point``), as the calibration finds them;
- KITTI: the 51 frames of ``kitti-odometry-06`` with their true camera (P0), 1.65 m above the
  road, level; no lane labels, so overlays only.

Prints one table (the network alone; with the second stage, ``model.lane_refine``; and with
the lanes then carried on to the frame's bottom, ``model.lane_extension``, as the service
does), and writes overlays (the last, in the web page's category colours) to ``docs/real/``:

    python benchmarks/lanes_real.py [--checkpoint lanes.pt] [--no-overlays] [--mirror]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parents[1])]

from calibration.vanishing_point import camera_angles, vanishing_point  # noqa: E402
from geometry.camera import mount_transform, project_with, projection_image_from_ego  # noqa: E402
from geometry.camera_file import read_camera  # noqa: E402
from geometry.transforms import se3_inverse  # noqa: E402
from mapping_service.workers.frame_previews import draw_lanes  # noqa: E402
from model.inference import NetworkLaneDetector  # noqa: E402
from model.openlane_files import read_ground_truth  # noqa: E402
from model.openlane_metric import Lane, aggregate, score_frame  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
DOCS = REPO / "docs" / "real"
#: TuSimple's thresholds, at its 1280 px width, and the sample's scale (512 px).
TUSIMPLE_PX, TUSIMPLE_POINTS, TUSIMPLE_SCALE = 20.0, 0.85, 512 / 1280
NOMINAL_HFOV_DEG, NOMINAL_HEIGHT_M = 55.0, 1.6
KITTI_HEIGHT_M = 1.65


def rgb(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)  # grayscale KITTI comes back as 3 channels
    if image is None:
        raise FileNotFoundError(path)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def level_mount(height_m: float) -> np.ndarray:
    return se3_inverse(mount_transform(height_m, 0.0, 0.0, 0.0))


def vanishing_mount(image: np.ndarray, K: np.ndarray, height_m: float) -> np.ndarray:
    """``T_cam_from_ego`` pitched and yawed as the frame's vanishing point says (level where
    none is found)."""
    vp = vanishing_point(image, K)
    pitch, yaw = (0.0, 0.0) if vp is None else camera_angles(K, vp.u, vp.v)
    return se3_inverse(mount_transform(height_m, pitch, 0.0, yaw))


#: Overlays are kept at most this wide (JPEG), small enough to live in the repository.
OVERLAY_WIDTH = 960


def save(image_rgb: np.ndarray, name: str, enabled: bool) -> None:
    if enabled:
        DOCS.mkdir(parents=True, exist_ok=True)
        scale = min(1.0, OVERLAY_WIDTH / image_rgb.shape[1])
        small = cv2.resize(image_rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        bgr = cv2.cvtColor(small, cv2.COLOR_RGB2BGR)
        cv2.imwrite(str(DOCS / name), bgr, [cv2.IMWRITE_JPEG_QUALITY, 80])


def openlane(detector, overlays: bool) -> dict:
    root = DATA / "openlane-example"
    scores, found, truth_n = [], 0, 0
    for k, ann in enumerate(sorted((root / "annotations").rglob("*.json"))):
        camera = read_camera(ann)
        image = rgb(root / "images" / ann.relative_to(root / "annotations").with_suffix(".jpg"))
        _, truth = read_ground_truth(ann)
        lanes = detector.detect(image, camera.K, camera.T_cam_from_ego)
        scores.append(score_frame(truth, [Lane(d.points, d.category) for d in lanes]))
        found, truth_n = found + len(lanes), truth_n + len(truth)
        save(
            draw_lanes(image, lanes, camera.K, camera.T_cam_from_ego), f"openlane-{k}.jpg", overlays
        )
    s = aggregate(scores)
    return {"frames": s.frames, "lanes found / true": f"{found} / {truth_n}", "F1": 100 * s.f1,
            "x near (m)": s.x_error_near, "z near (m)": s.z_error_near}  # fmt: skip


def nominal_camera(width: int, height: int) -> np.ndarray:
    f = (width / 2) / np.tan(np.radians(NOMINAL_HFOV_DEG / 2))
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


def lane_columns(points: np.ndarray, P: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The image column of a 3D lane at each of ``rows`` (-2 where it is not there)."""
    uv, depth = project_with(P, points)
    seen = np.isfinite(uv).all(1) & (depth > 0.5)
    uv = uv[seen]
    out = np.full(len(rows), -2.0)
    if len(uv) < 2:
        return out
    order = np.argsort(uv[:, 1])
    v, u = uv[order, 1], uv[order, 0]
    inside = (rows >= v[0]) & (rows <= v[-1])
    out[inside] = np.interp(rows[inside], v, u)
    return out


def tusimple_frame(pred: list[np.ndarray], gt: list[np.ndarray], rows: np.ndarray):
    """TuSimple's per-image accuracy, FP and FN rates."""
    thresh_px = TUSIMPLE_PX * TUSIMPLE_SCALE
    matched, accs = 0, []
    for g in gt:
        valid = g >= 0
        slope = np.polyfit(rows[valid], g[valid], 1)[0] if valid.sum() > 1 else 0.0
        thresh = thresh_px / np.cos(np.arctan(slope))
        best = max(
            (float(np.mean(np.abs(p[valid] - g[valid]) < thresh)) for p in pred), default=0.0
        )
        matched += best >= TUSIMPLE_POINTS
        accs.append(best)
    fn = len(gt) - matched
    if len(gt) > 4 and fn > 0:
        fn -= 1
    total = sum(accs) - (min(accs) if len(gt) > 4 else 0.0)
    n = max(min(4.0, len(gt)), 1.0)
    return total / n, (len(pred) - matched) / len(pred) if pred else 0.0, fn / n


def tusimple(detector, overlays: bool, vanishing: bool = False) -> dict:
    root = DATA / "tusimple-sample"
    results = []
    for k, line in enumerate((root / "label_data.json").read_text().splitlines()):
        label = json.loads(line)
        image = rgb(root / label["raw_file"])
        h, w = image.shape[:2]
        K = nominal_camera(w, h)
        T = (
            vanishing_mount(image, K, NOMINAL_HEIGHT_M)
            if vanishing
            else level_mount(NOMINAL_HEIGHT_M)
        )
        rows = np.asarray(label["h_samples"], dtype=float)
        lanes = detector.detect(image, K, T)
        P = projection_image_from_ego(K, T)
        pred = [lane_columns(d.points, P, rows) for d in lanes]
        gt = [np.asarray(g, dtype=float) for g in label["lanes"] if any(x >= 0 for x in g)]
        results.append(tusimple_frame(pred, gt, rows))
        save(draw_lanes(image, lanes, K, T), f"tusimple-{k}.jpg", overlays and vanishing)
    acc, fp, fn = np.mean(results, axis=0)
    return {"frames": len(results), "accuracy": acc, "FP": fp, "FN": fn}


def kitti(detector, overlays: bool) -> dict:
    root = DATA / "kitti-odometry-06"
    p0 = [float(v) for v in (root / "calib_P0_P1.txt").read_text().split()[:12]]  # P0's row
    K = np.array(p0).reshape(3, 4)[:, :3]
    T = level_mount(KITTI_HEIGHT_M)
    frames = sorted((root / "image_0").glob("*.png"))
    counts = []
    for k, path in enumerate(frames):
        image = rgb(path)
        lanes = detector.detect(image, K, T)
        counts.append(len(lanes))
        if k % 10 == 0:
            save(draw_lanes(image, lanes, K, T), f"kitti-{k:03d}.jpg", overlays)
    return {"frames": len(frames), "lanes per frame (median)": float(np.median(counts)),
            "frames with none": sum(c == 0 for c in counts)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="default: the shipped lane network")
    parser.add_argument("--no-overlays", action="store_true", help="write no images to docs/")
    parser.add_argument(
        "--mirror", action="store_true", help="average each frame with its mirror (slower)"
    )
    args = parser.parse_args()
    overlays = not args.no_overlays
    stages = (("network alone", False, False), ("with the second stage", True, False),
              ("second stage, carried to the frame's bottom", True, True))  # fmt: skip
    for stage, refine, extend in stages:  # the overlays show the last: what the service does
        detector = NetworkLaneDetector(
            args.checkpoint, refine=refine, extend=extend, mirror=args.mirror
        )
        last = extend
        for name, run in (("OpenLane, true camera", openlane),
                          ("TuSimple, nominal camera", tusimple),
                          ("TuSimple, nominal focal, vanishing-point pitch and yaw",
                           lambda d, o: tusimple(d, o, vanishing=True)),
                          ("KITTI 06, true camera", kitti)):  # fmt: skip
            row = run(detector, overlays and last)
            cells = ", ".join(
                f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()
            )
            print(f"| {name} | {stage} | {cells} |")
    if overlays:
        print(f"overlays in {DOCS.relative_to(REPO)}/")


if __name__ == "__main__":
    main()
