"""Fusion at city scale: a long road (``benchmarks/map_scale_world.py``, 50 km by default) driven
by a fleet whose drives move out along it, so that the mapped road grows from 1 km to the
whole road at about the same traffic per kilometre. Each drive's lanes come from the road's
true lines through the fitted detector noise model (``benchmarks/fusion_traversals.py``, no
rendering), are written to a fresh embedded database as the lane worker writes them, and go
through the service's own map stage (``mapping_service.workers.map_stage.run_fusion``: the
cells the drive came near are fused again). Printed: the fusion time per upload (median over
the uploads around each size of the mapped road) and the process's memory as the road grows,
then the published map's accuracy over stretches of the whole road.

    python benchmarks/map_scale.py [--km 50] [--drives 500] [--json]

``--json`` prints one JSON list of objects with ``road_km``, ``seconds_per_upload`` and
``rss_mb`` (and more), in order of growth.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks.* beside this file

import numpy as np  # noqa: E402
from sqlalchemy import func, select  # noqa: E402

from benchmarks.detector_noise import OUT as NOISE_FILE  # noqa: E402
from benchmarks.fusion_traversals import simulated_traversal, true_lines  # noqa: E402
from benchmarks.map_scale_world import growing_fleet, long_world  # noqa: E402
from benchmarks.map_scale_writes import published_lines, write_segment  # noqa: E402
from benchmarks.map_scoring import Stretch, score  # noqa: E402
from geometry.polyline import bounding_box, boxes_near  # noqa: E402
from mapping_service.core.migrations import upgrade  # noqa: E402
from mapping_service.core.settings import Settings  # noqa: E402
from mapping_service.core.tables import MapLane  # noqa: E402
from mapping_service.workers.context import make_context  # noqa: E402
from mapping_service.workers.map_stage import run_fusion  # noqa: E402
from sim.detector_model import DetectorNoise  # noqa: E402

CHECKPOINTS_KM = (1, 2, 5, 10, 20, 50)
#: Uploads around each checkpoint whose fusion times are summarised.
WINDOW = 15
#: Accuracy is scored over stretches this long (m), one every ``SCORE_EVERY_M``.
SCORE_M, SCORE_EVERY_M = 500.0, 2500.0


class _NoQueue:
    def send(self, task: str, segment_id: str) -> None:  # the benchmark calls fusion itself
        pass


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def accuracy(world, lines: list[np.ndarray], conf: list[float], km: float) -> dict:
    """Median over stretches of the road of each score (``benchmarks/map_scoring.py``)."""
    centre = world.centreline.point(np.arange(0.0, world.centreline.length, 1.0), 0.0)[:, :2]
    truth = [ln[:, :2] for ln in true_lines(world)]
    boxes = np.array([bounding_box(ln) for ln in lines]) if lines else np.zeros((0, 4))
    found = []
    for s0 in np.arange(SCORE_EVERY_M / 2, km * 1000.0 - SCORE_M, SCORE_EVERY_M):
        lo, hi = int(s0 - 50), int(s0 + SCORE_M + 50)
        part = centre[lo:hi]
        near = boxes_near(bounding_box(part), boxes, 20.0)
        here = [truth_ln[lo:hi] for truth_ln in truth]
        stretch = Stretch(part, 50.0, 50.0 + SCORE_M)
        found.append(score(here, [lines[i] for i in near], [conf[i] for i in near], stretch))
    keys = ("lateral_p50_m", "lateral_p90_m", "ap_0_5", "ap_1_0", "completeness_0_5",
            "correctness_0_5")  # fmt: skip
    return {k: float(np.nanmedian([f[k] for f in found])) for k in keys} | {"stretches": len(found)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--km", type=float, default=50.0, help="the road's length")
    ap.add_argument("--drives", type=int, default=500)
    ap.add_argument("--vehicles", type=int, default=50)
    ap.add_argument("--duration-s", type=float, default=60.0, help="each segment's length")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="print one JSON list instead")
    args = ap.parse_args()
    started = time.perf_counter()
    noise = DetectorNoise.read(NOISE_FILE)
    world = long_world(args.seed, args.km * 1000.0 + 600.0)
    fleet = growing_fleet(world, args.drives, args.vehicles, args.duration_s, 1.0, args.seed)
    vehicles = sorted({p.vehicle.device_id for p, _ in fleet})
    tmp = tempfile.TemporaryDirectory(prefix="lanemap-scale-")
    data = Path(tmp.name)
    settings = Settings(data_dir=data, database_url=f"sqlite:///{data / 'map.sqlite'}")
    upgrade(settings.resolved_database_url)
    ctx = make_context(settings, _NoQueue())
    done = []
    for k, (plan, front_km) in enumerate(fleet):
        contributor = vehicles.index(plan.vehicle.device_id) + 1
        trav, _ = simulated_traversal(world, plan, noise, seed=k, contributor=contributor)
        write_segment(ctx.sessions, trav, world.enu)
        t0 = time.perf_counter()
        status = run_fusion(ctx, trav.segment_id)
        seconds = time.perf_counter() - t0
        done.append({"front_km": front_km, "seconds": seconds, "rss_mb": rss_mb()})
        if status != "mapped":
            raise RuntimeError(f"{trav.segment_id} ended {status}")
        if not args.json and k % 25 == 0:
            print(f"  {k + 1} uploads, road {front_km:.1f} km, {seconds:.2f} s", flush=True)
    rows = []
    fronts = np.array([d["front_km"] for d in done])
    warm = int(np.sum(fronts <= fronts[0]))
    for c in CHECKPOINTS_KM:
        if c > args.km + 1e-9:
            continue
        k = int(np.flatnonzero(fronts <= fronts[np.argmin(np.abs(fronts - c))])[-1])
        # The uploads around it; the first ones, which build the first kilometre from an
        # empty map, are in none.
        lo = max(0, min(max(k - WINDOW // 2, warm), len(done) - WINDOW))
        near = done[lo : lo + WINDOW]
        rows.append({
            "road_km": c,
            "uploads": k + 1,
            "seconds_per_upload": float(np.median([d["seconds"] for d in near])),
            "seconds_p90": float(np.percentile([d["seconds"] for d in near], 90)),
            "rss_mb": float(np.median([d["rss_mb"] for d in near])),
        })  # fmt: skip
    with ctx.sessions() as s:
        n_lanes = s.scalar(select(func.count()).select_from(MapLane))
        n_cells = s.scalar(select(func.count(func.distinct(MapLane.cell))))
    lines, conf = published_lines(ctx.sessions, world.enu)
    quality = accuracy(world, lines, conf, args.km)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"\n{args.drives} drives of {args.duration_s:g} s by {args.vehicles} vehicles along a "
          f"{args.km:g} km road, fitted detector noise, embedded database; fusion time of "
          f"each upload (median over the {WINDOW} uploads around each size; the {warm} that "
          f"build the first km from an empty map are left out)\n")  # fmt: skip
    print("| mapped road | uploads so far | fusion per upload (median) | p90 | memory (RSS) |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['road_km']:g} km | {r['uploads']} | {r['seconds_per_upload']:.2f} s "
              f"| {r['seconds_p90']:.2f} s | {r['rss_mb']:.0f} MB |")  # fmt: skip
    last, first = rows[-1]["seconds_per_upload"], rows[0]["seconds_per_upload"]
    print(f"\ntime per upload at {rows[-1]['road_km']:g} km / at {rows[0]['road_km']:g} km: "
          f"{last / first:.2f}; {n_lanes} map lanes in {n_cells} cells")  # fmt: skip
    print(f"\npublished map over {quality['stretches']} stretches of {SCORE_M:g} m (medians):")
    print("| lateral p50 | p90 | AP@0.5 | AP@1.0 | complete 0.5 m | correct 0.5 m |")
    print("|---|---|---|---|---|---|")
    print(f"| {quality['lateral_p50_m']:.3f} m | {quality['lateral_p90_m']:.3f} m "
          f"| {quality['ap_0_5']:.2f} | {quality['ap_1_0']:.2f} "
          f"| {quality['completeness_0_5']:.2f} | {quality['correctness_0_5']:.2f} |")  # fmt: skip
    print(f"\nwall time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
