"""What fusion can make of the crowd, without waiting for the detector: the map-quality street
(``benchmarks/map_quality_world.py``: 20 traversals by 5 vehicles, both directions, each
vehicle its own GPS receiver) driven without rendering, each traversal's lanes made from the
world's true lines through the noise model fitted to the shipped detector
(``benchmarks/detector_noise.json``, ``sim.detector_model``), placed and tracked as the lane
worker does (``benchmarks/fusion_traversals.py``), fused by ``fusion.fuse`` and scored against
the true lines (``benchmarks/map_scoring.py``) after 1, 2, 5, 10 and 20 traversals.

    python benchmarks/fusion_quality.py [--json] [--scatter-m X] [--untracked] [--repeats N]
        [--knot-m M] [--no-pairwise] [--true-poses] [--plot PNG]

``--scatter-m`` sets the detector's lateral scatter (default: the fitted one), e.g. 0.2 for
the perception issue's target. ``--repeats`` draws the detections and the receivers' errors
anew N times (the same drives and receivers) and reports the median of each score: with five
receivers on one street, where the map sits is mostly the chance of their biases' mean.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks.* beside this file

import numpy as np  # noqa: E402

from benchmarks.detector_noise import OUT as NOISE_FILE  # noqa: E402
from benchmarks.fusion_traversals import simulated_traversal, true_lines  # noqa: E402
from benchmarks.map_quality_plot import draw_curves  # noqa: E402
from benchmarks.map_quality_world import REQUEST  # noqa: E402
from benchmarks.map_scoring import Stretch, score  # noqa: E402
from fusion.fuse import fuse  # noqa: E402
from fusion.traversal_lines import traversal_lines  # noqa: E402
from fusion.types import FusionConfig  # noqa: E402
from geometry.polyline import point_to_polyline_distance  # noqa: E402
from sim.detector_model import DetectorNoise  # noqa: E402
from sim.recorder import plan_segments  # noqa: E402
from sim.world import generate_world  # noqa: E402

CHECKPOINTS = (1, 2, 5, 10, 20)
KEYS = ("traversals", "lateral_p50_m", "lateral_p90_m", "ap_0_5", "ap_1_0", "ap_1_5",
        "completeness_0_5", "correctness_0_5")  # fmt: skip


def run_once(world, plans, noise: DetectorNoise, repeat: int, args, cfg) -> list[dict]:
    vehicles = sorted({p.vehicle.device_id for p in plans})
    travs = [
        simulated_traversal(world, p, noise, seed=10_000 * repeat + k,
                            contributor=vehicles.index(p.vehicle.device_id) + 1,
                            tracked=not args.untracked, true_poses=args.true_poses,
                            gps_draw=repeat)[0]
        for k, p in enumerate(plans)
    ]  # fmt: skip
    lines = {t.segment_id: traversal_lines(t, cfg) for t in travs}
    centre = world.centreline.point(np.arange(0.0, world.centreline.length, 1.0), 0.0)[:, :2]
    stretch = Stretch(centre, REQUEST.start_station, REQUEST.start_station + REQUEST.stretch_m)
    truth = [ln[:, :2] for ln in true_lines(world)]
    rows = []
    for n in CHECKPOINTS:
        result = fuse(travs[:n], cfg, lines={t.segment_id: lines[t.segment_id] for t in travs[:n]})
        pred = [ln.points[:, :2] for ln in result.lanes]
        rows.append({"traversals": n, **score(truth, pred, [ln.confidence for ln in result.lanes],
                                              stretch)})  # fmt: skip
    # The last map as the service serves it: lanes seen by 3 traversals from 2 devices.
    served = [ln for ln in result.lanes if ln.n_observations >= 3 and ln.n_devices >= 2
              and not ln.retired]  # fmt: skip
    rows.append(
        {
            "traversals": f"{n} (as served)",
            **score(
                truth,
                [ln.points[:, :2] for ln in served],
                [ln.confidence for ln in served],
                stretch,
            ),
        }
    )
    return rows


def change_rows(world, plans, noise: DetectorNoise, cfg: FusionConfig) -> list[dict]:
    """The street's first dashed line right of the centre repainted away after the first 10
    traversals: after each of the next 6 (all missing it), is it still served?"""
    vehicles = sorted({p.vehicle.device_id for p in plans})
    line = world.section.lines()[len(world.section.lines()) // 2 + 1]
    truth = true_lines(world)[len(world.section.lines()) // 2 + 1][:, :2]
    gone = frozenset({line.line_id})
    travs = [
        simulated_traversal(world, p, noise, seed=k, removed=gone if k >= 10 else frozenset(),
                            contributor=vehicles.index(p.vehicle.device_id) + 1)[0]
        for k, p in enumerate(plans[:16])
    ]  # fmt: skip
    lines = {t.segment_id: traversal_lines(t, cfg) for t in travs}
    rows = []
    for n in range(10, 17):
        result = fuse(travs[:n], cfg, lines={t.segment_id: lines[t.segment_id] for t in travs[:n]})
        on = [ln for ln in result.lanes
              if np.median(point_to_polyline_distance(ln.points[:, :2], truth)) < 0.75]  # fmt: skip
        missed = max((ln.missed_since_seen for ln in on), default=0)
        served = sum(not ln.retired for ln in on)
        rows.append({"missed_by": n - 10, "lanes_on_it": len(on), "served": served,
                     "missed_since_seen": missed})  # fmt: skip
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON list instead")
    ap.add_argument("--scatter-m", type=float, default=None, help="the detector's lateral scatter")
    ap.add_argument("--noise", type=Path, default=NOISE_FILE, help="the fitted noise model")
    ap.add_argument("--untracked", action="store_true", help="fuse without the lane tracking")
    ap.add_argument(
        "--true-poses",
        action="store_true",
        help="place the detections at the true poses (no GPS error: fusion's ceiling)",
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plot", type=Path, default=None, help="draw the curves into this PNG")
    ap.add_argument(
        "--change",
        action="store_true",
        help="instead: a line repainted away, and when it leaves the map",
    )
    ap.add_argument(
        "--knot-m",
        type=float,
        default=FusionConfig.knot_m,
        help="registration knots apart along a traversal (0: one rigid shift)",
    )
    ap.add_argument("--knot-step-m", type=float, default=FusionConfig.knot_step_m)
    ap.add_argument(
        "--no-pairwise",
        action="store_true",
        help="register each traversal to the map built so far (the old way)",
    )
    args = ap.parse_args()
    noise = DetectorNoise.read(args.noise)
    if args.scatter_m is not None:
        noise = noise.with_scatter(args.scatter_m)
    started = time.perf_counter()
    world = generate_world(REQUEST.seed, REQUEST.preset)
    plans = plan_segments(world, REQUEST)
    cfg = FusionConfig(
        knot_m=args.knot_m, knot_step_m=args.knot_step_m, pairwise=not args.no_pairwise
    )
    if args.change:
        print("| traversals that missed it | fused lanes on the removed line | served "
              "| their misses since last seen |\n|---|---|---|---|")  # fmt: skip
        for r in change_rows(world, plans, noise, cfg):
            print(f"| {r['missed_by']} | {r['lanes_on_it']} | {r['served']} "
                  f"| {r['missed_since_seen']} |")  # fmt: skip
        return 0
    runs = [run_once(world, plans, noise, r, args, cfg) for r in range(args.repeats)]
    rows = [
        {k: (n if k == "traversals" else float(np.median([run[i][k] for run in runs])))
         for k in KEYS}
        for i, n in enumerate([*CHECKPOINTS, f"{CHECKPOINTS[-1]} (as served)"])
    ]  # fmt: skip
    curve = rows[: len(CHECKPOINTS)]
    if args.plot is not None:
        draw_curves(curve, args.plot)
    if args.json:
        print(json.dumps(curve))
        return 0
    given = args.scatter_m is not None
    print("detector noise model", f"(lateral scatter set to {args.scatter_m:g} m)" if given
          else f"({args.noise.name})")  # fmt: skip
    print("| term | value |\n|---|---|")
    for k, v in noise.to_json().items():
        print(f"| {k} | {v:g} |")
    placing = "each against the map so far" if args.no_pairwise else "pairwise first"
    print(f"\n{REQUEST.segments} traversals by {REQUEST.vehicles} vehicles of the urban street "
          f"({REQUEST.stretch_m:g} m), {'untracked' if args.untracked else 'tracked'}, "
          f"registration knots every {args.knot_m:g} m (0: rigid), {placing}; median of "
          f"{args.repeats} noise draws\n")  # fmt: skip
    print("| traversals | lateral p50 | p90 | AP@0.5 | AP@1.0 | AP@1.5 | complete 0.5 m "
          "| correct 0.5 m |\n|---|---|---|---|---|---|---|---|")  # fmt: skip
    for r in rows:
        print(f"| {r['traversals']} | {r['lateral_p50_m']:.3f} m | {r['lateral_p90_m']:.3f} m "
              f"| {r['ap_0_5']:.2f} | {r['ap_1_0']:.2f} | {r['ap_1_5']:.2f} "
              f"| {r['completeness_0_5']:.2f} | {r['correctness_0_5']:.2f} |")  # fmt: skip
    print(f"\nwall time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
