"""Where the map-quality benchmark's error comes from, read from the database its last run
left (run ``benchmarks/map_quality.py`` first):

- the detector's scatter: each detection's nearest 30 m, its median offset from the true line
  it lies nearest, per traversal and true line: the standard deviation and the correlation of
  successive detections (only offsets within 1.5 m, half a lane, are counted);
- fusion with each traversal's offset taken from the true map (an oracle) instead of
  estimated: what fusion would reach if the offsets were right.

    python benchmarks/map_quality_diagnosis.py [--track]

``--track`` first follows each traversal's stored lanes through its frames as the lane worker
does (``fusion.lane_tracking``): for a database the service filled with
``LANEMAP_LANE_TRACKING=0`` (or before the worker tracked), to see what tracking changes.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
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
from fusion.types import FusionConfig  # noqa: E402
from geometry.polyline import arc_length  # noqa: E402
from geometry.station_frame import StationFrame  # noqa: E402
from mapping_service.core.database import make_engine, session_factory  # noqa: E402
from mapping_service.core.tables import Segment  # noqa: E402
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


def scatter(trav, truth) -> tuple[float, float]:
    frames = [StationFrame(t) for t in truth]
    stds, corrs = [], []
    for t in trav:
        per_line: dict[int, list[float]] = {}
        for lane in t.lanes:
            near = lane.points[arc_length(lane.points[:, :2]) <= 30.0, :2]
            if len(near) < 2:
                continue
            d = [float(np.median(f.project(near)[1])) for f in frames]
            k = int(np.argmin(np.abs(d)))
            if abs(d[k]) < 1.5:
                per_line.setdefault(k, []).append(d[k])
        for v in per_line.values():
            if len(v) >= 5:
                stds.append(np.std(v))
                corrs.append(np.corrcoef(v[:-1], v[1:])[0, 1])
    return float(np.median(stds)), float(np.median(corrs))


def tracked(t):
    lanes = tuple(r.lane for r in track_lanes(t.lanes, t.path))
    return dataclasses.replace(t, lanes=lanes)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--track", action="store_true", help="track the stored lanes first")
    args = ap.parse_args()
    truth, stretch, enu, _ = world_truth(traversals()[0])
    trav = load(enu)
    if args.track:
        trav = [tracked(t) for t in trav]
    std, corr = scatter(trav, truth)
    print(
        f"{len(trav)} traversals{' (tracked here)' if args.track else ''}; a detection's "
        f"offset from its true line: std {std:.2f} m "
        f"(median over traversals and lines); successive detections correlated {corr:.2f}"
    )
    cfg = FusionConfig()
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
    print("| offsets | lanes seen by | AP@1.0 | lateral p50 | p90 | correct 0.5 m |")
    print("|---|---|---|---|---|---|")
    for name, result in (("estimated", fuse(trav, cfg, lines=lines)),
                         ("from the true map", fuse(trav, pinned, lines=oracle))):  # fmt: skip
        for k in (1, 3, 6):
            sel = [ln for ln in result.lanes if ln.n_observations >= k]
            r = score(truth, [ln.points[:, :2] for ln in sel], [ln.confidence for ln in sel],
                      stretch)  # fmt: skip
            print(f"| {name} | {k}+ | {r['ap_1_0']:.2f} | {r['lateral_p50_m']:.2f} m | "
                  f"{r['lateral_p90_m']:.2f} m | {r['correctness_0_5']:.2f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
