"""Where the map-quality benchmark's error comes from, read from the database its last run
left (run ``benchmarks/map_quality.py`` first):

- the detections' scatter: each detection's nearest 30 m, its median offset from the true line
  it lies nearest, per traversal and true line: the standard deviation and the correlation of
  successive detections (only offsets within 1.5 m, half a lane, are counted), and the median
  distance of a detection from its nearest true line over all of them. Each four ways: placed
  where the worker put them (its trajectory over the GPS, each traversal shifted by the one
  offset that best lays it onto the true map) or placed with the simulator's true poses
  (each detection taken back into the ego frame of the worker's pose, its position on the
  driven path heading along it, and put down at the true pose: the detector and the camera
  alone); as stored, or followed through the frames here (``fusion.lane_tracking``, as the
  lane worker does by default: for a database filled with ``LANEMAP_LANE_TRACKING=0``);
- with ``--redetect``, two more rows: the recorded frames detected again (the shipped network
  and its second stage, at the service's 2 frames a second) with each segment's true camera
  and put down at the true poses, as detected and tracked: the detector alone, without the
  self-calibrated camera's error;
- fusion with each traversal's offset taken from the true map (an oracle) instead of
  estimated: what fusion would reach if the offsets were right;
- the cameras the service fitted against the true ones (focal length, height, pitch).

    python benchmarks/map_quality_diagnosis.py [--redetect]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from datetime import datetime
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from sqlalchemy import select  # noqa: E402

from benchmarks.map_quality import world_truth  # noqa: E402
from benchmarks.map_quality_world import DATA, traversals  # noqa: E402
from benchmarks.map_scoring import score  # noqa: E402
from fusion.fuse import fuse  # noqa: E402
from fusion.lane_tracking import track_lanes  # noqa: E402
from fusion.offsets import MapPoints, search_offset  # noqa: E402
from fusion.traversal_lines import traversal_lines  # noqa: E402
from fusion.types import FrameLane, FusionConfig, Traversal  # noqa: E402
from geometry.polyline import arc_length  # noqa: E402
from geometry.station_frame import StationFrame  # noqa: E402
from geometry.transforms import transform_points  # noqa: E402
from mapping_service.core.database import make_engine, session_factory  # noqa: E402
from mapping_service.core.tables import Calibration, Segment  # noqa: E402
from mapping_service.map import fusion_repository as repo  # noqa: E402
from mapping_service.map import fusion_rows as rows  # noqa: E402


def load(enu):
    engine = make_engine(f"sqlite:///{DATA / 'service' / 'lanemap.sqlite'}")
    with session_factory(engine)() as s:
        segs = list(s.scalars(select(Segment).where(Segment.path.is_not(None))))
        ids = [g.id for g in segs]
        obs, verdicts = repo.observations(s, ids, "1"), repo.verdicts(s, ids)
        out = [
            rows.with_lanes(rows.traversal(g, verdicts.get(g.id)), g,
                            [o for o in obs if o.segment_id == g.id], enu)
            for g in segs
        ]  # fmt: skip
    engine.dispose()
    return out


def nearest_part(lane) -> np.ndarray:
    """A detection's nearest 30 m (2D), the stretch every measure here reads."""
    return lane.points[arc_length(lane.points[:, :2]) <= 30.0, :2]


def scatter(trav, truth) -> tuple[float, float, float]:
    """The offset std and successive correlation (offsets within 1.5 m, per traversal and true
    line, median over them) and the median distance to the nearest true line over all
    detections."""
    frames = [StationFrame(t) for t in truth]
    stds, corrs, dist = [], [], []
    for t in trav:
        per_line: dict[int, list[float]] = {}
        for lane in t.lanes:
            near = nearest_part(lane)
            if len(near) < 2:
                continue
            d = [float(np.median(f.project(near)[1])) for f in frames]
            k = int(np.argmin(np.abs(d)))
            dist.append(abs(d[k]))
            if abs(d[k]) < 1.5:
                per_line.setdefault(k, []).append(d[k])
        for v in per_line.values():
            if len(v) >= 5:
                stds.append(np.std(v))
                corrs.append(np.corrcoef(v[:-1], v[1:])[0, 1])
    return float(np.median(stds)), float(np.median(corrs)), float(np.median(dist))


def tracked(t):
    return dataclasses.replace(t, lanes=tuple(r.lane for r in track_lanes(t.lanes, t.path)))


def shifted(t, ref, cfg):
    """The traversal moved by the one offset that best lays its detections onto the map."""
    near = [nearest_part(ln) for ln in t.lanes]
    if not near:
        return t
    pts = np.concatenate(near)
    o = np.array([*search_offset(pts, np.ones(len(pts)), ref, cfg), 0.0])
    lanes = tuple(dataclasses.replace(ln, points=ln.points + o) for ln in t.lanes)
    return dataclasses.replace(t, lanes=lanes, path=t.path + o)


def started(folder: Path) -> datetime:
    """When a recorded traversal started (what it was uploaded with)."""
    truth = json.loads((folder / "gps_truth.json").read_text())
    return datetime.fromisoformat(truth["recorded_at"])


def poses_of(folder: Path) -> np.ndarray:
    """A recorded traversal's true ``T_enu_from_ego`` per video frame."""
    frames = json.loads((folder / "poses.json").read_text())["frames"]
    return np.array([f["T_enu_from_ego"] for f in frames])


def true_poses() -> dict[datetime, np.ndarray]:
    """Each recorded traversal's true poses, by its start time."""
    return {started(folder): poses_of(folder) for folder in traversals()}


def placed_truly(t, poses: np.ndarray):
    """The traversal's detections put down at the true poses (see the module's text)."""
    path = t.path[:, :2]
    every = max(1, round(len(poses) / len(path)))  # video frames per point of the path
    ahead = np.gradient(path, axis=0)
    ahead /= np.linalg.norm(ahead, axis=1, keepdims=True)
    lanes = []
    for ln in t.lanes:
        j = min(ln.frame_index // every, len(path) - 1)
        h = ahead[j]
        rel = ln.points[:, :2] - path[j]
        ego = np.column_stack([rel @ [h[1], -h[0]], rel @ h, ln.points[:, 2] - t.path[j, 2]])
        T = poses[min(ln.frame_index, len(poses) - 1)]
        lanes.append(dataclasses.replace(ln, points=transform_points(T, ego)))
    return dataclasses.replace(t, lanes=tuple(lanes))


def redetected(folders: list[Path] | None = None, every_s: float = 0.5) -> list[Traversal]:
    """Each recorded traversal (or those given) detected again with its true camera, at its
    true poses."""
    from geometry.camera_file import camera_from_json
    from model.lane_detector import NetworkLaneDetector
    from model.segment_data import decode_video

    detector, out = NetworkLaneDetector(device="cpu"), []
    for folder in traversals() if folders is None else folders:
        cal = json.loads((folder / "calibration.json").read_text())
        camera, T = camera_from_json(cal, "truth"), poses_of(folder)
        frames, fps, _ = decode_video(folder / "video.mp4")
        lanes = []
        for c in range(0, min(len(frames), len(T)), max(1, round(every_s * fps))):
            for ln in detector.detect(frames[c], camera.K, camera.T_cam_from_ego):
                if len(ln.points) >= 2:
                    pts = transform_points(T[c], ln.points)
                    lanes.append(FrameLane(pts, ln.category, ln.score, c))
        out.append(Traversal(folder.name, 0, cal.get("device_id", ""), started(folder), 1.0,
                             tuple(lanes), T[:, :3, 3]))  # fmt: skip
    return out


def camera_errors() -> None:
    """The fitted cameras against the recording's true ones."""
    truth = {}
    for folder in traversals():
        cal = json.loads((folder / "calibration.json").read_text())
        truth[started(folder).replace(tzinfo=None)] = cal
    engine = make_engine(f"sqlite:///{DATA / 'service' / 'lanemap.sqlite'}")
    with session_factory(engine)() as s:
        query = select(Segment.recorded_at, Calibration.verdict, Calibration.result).join(
            Calibration, Calibration.segment_id == Segment.id
        )
        rows = s.execute(query).all()
    engine.dispose()
    focal, height, pitch, verdicts = [], [], [], []
    for recorded_at, verdict, got in rows:
        true = truth.get(recorded_at.replace(tzinfo=None))
        if true is None or got.get("camera_height_m") is None:
            continue
        fx = got["K"][0][0] if "K" in got else got["intrinsic"][0][0]
        focal.append(100 * (fx / true["intrinsic"][0][0] - 1))
        height.append(got["camera_height_m"] - true["camera_height_m"])
        pitch.append(got["pitch_deg"] - true["pitch_deg"])
        verdicts.append(verdict)
    print(f"\nthe fitted cameras ({len(focal)} segments, {verdicts.count('calibrated')} "
          "'calibrated'): error median (min to max)")  # fmt: skip
    for name, v, unit in (("focal length", focal, "%"), ("height", height, " m"),
                          ("pitch", pitch, " deg")):  # fmt: skip
        print(f"  {name}: {np.median(v):+.2f}{unit} ({min(v):+.2f} to {max(v):+.2f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--redetect", action="store_true", help="detect again with the true cameras")
    args = ap.parse_args()
    truth, stretch, enu, _ = world_truth(traversals()[0])
    trav = load(enu)
    cfg = FusionConfig()
    ref = MapPoints.of(truth)
    poses = true_poses()
    print(f"{len(trav)} traversals; each detection's nearest 30 m against the true lines")
    print("| placed | lanes | offset std (per line) | successive correlated | median distance |")
    print("|---|---|---|---|---|")
    placements = (("by the worker, shifted", lambda t: shifted(t, ref, cfg)),
                  ("at the true poses", lambda t: placed_truly(t, poses[t.seen_at])))  # fmt: skip
    for placed, put in placements:
        for name, how in (("as stored", lambda t: t), ("tracked here", tracked)):
            ts = [how(put(t)) for t in trav if t.path is not None]
            std, corr, dist = scatter(ts, truth)
            print(f"| {placed} | {name} | {std:.2f} m | {corr:.2f} | {dist:.2f} m |")
    again = {}
    if args.redetect:
        raw = redetected()
        again = {"true camera and poses, as detected": raw,
                 "true camera and poses, tracked": [tracked(t) for t in raw]}  # fmt: skip
        for name, ts in again.items():
            std, corr, dist = scatter(ts, truth)
            placed, _, lanes = name.partition(", ")
            print(f"| {placed} | {lanes} | {std:.2f} m | {corr:.2f} | {dist:.2f} m |")
    lines = {t.segment_id: traversal_lines(t, cfg) for t in trav}
    ref = MapPoints.of(truth)
    oracle = {}
    for t in trav:
        if lines[t.segment_id]:
            pts = np.concatenate([ln.points[:, :2] for ln in lines[t.segment_id]])
            o = search_offset(pts, np.ones(len(pts)), ref, cfg)
            oracle[t.segment_id] = [dataclasses.replace(ln, points=ln.points + [*o, 0.0])
                                    for ln in lines[t.segment_id]]  # fmt: skip
    pinned = dataclasses.replace(cfg, offset_search_m=0.0, offset_prior_m=1e-6)
    print("| traversals' offsets | lanes seen by | AP@0.5 | AP@1.0 | lateral p50 | p90 "
          "| correct 0.5 m |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    results = {"estimated": fuse(trav, cfg, lines=lines),
               "from the true map": fuse(trav, pinned, lines=oracle)}  # fmt: skip
    results.update({name: fuse(ts, pinned) for name, ts in again.items()})  # no GPS error
    for name, result in results.items():
        for k in (1, 3, 6):
            sel = [ln for ln in result.lanes if ln.n_observations >= k]
            r = score(truth, [ln.points[:, :2] for ln in sel], [ln.confidence for ln in sel],
                      stretch)  # fmt: skip
            print(f"| {name} | {k}+ | {r['ap_0_5']:.2f} | {r['ap_1_0']:.2f} | "
                  f"{r['lateral_p50_m']:.2f} m | "
                  f"{r['lateral_p90_m']:.2f} m | {r['correctness_0_5']:.2f} |")  # fmt: skip
    camera_errors()
    return 0


if __name__ == "__main__":
    sys.exit(main())
