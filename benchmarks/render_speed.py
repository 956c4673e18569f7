"""Rendering speed and memory of the synthetic world.

Prints, in one run on this machine:
- the renderer's per-frame stage times (median ms) at 480x320, with 1 and 4 samples per pixel;
- end-to-end `simulate` throughput (frames/s: render, lane ground truth, H.264, files) with one
  and two rendering processes;
- the peak resident memory of a whole `lanemap simulate` process tree recording one long
  segment (default 600 frames).

    python benchmarks/render_speed.py [--frames 60] [--memory-frames 600]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from sim.recorder import SimulationRequest, plan_segments, simulate
from sim.renderer import Renderer
from sim.world import generate_world

STAGES = ("mesh", "raster", "shade", "finish")


def stage_times(frames: int, supersample: int) -> dict[str, float]:
    world = generate_world(0, "rural")
    req = SimulationRequest(out=Path("unused"), frames=frames)
    plan = plan_segments(world, req)[0]
    renderer = Renderer(world, supersample)
    samples: dict[str, list[float]] = {k: [] for k in (*STAGES, "total")}
    for k, t in enumerate(plan.times):
        T = plan.trajectory.T_enu_from_ego(float(t)) @ plan.vehicle.T_ego_from_cam
        start = time.perf_counter()
        renderer.render(
            plan.vehicle.camera,
            T,
            float(t),
            plan.trajectory.station_at(float(t)),
            plan.trajectory.direction,
            plan.lighting,
            k,
        )
        samples["total"].append(time.perf_counter() - start)
        for name in STAGES:
            samples[name].append(renderer.last_timings[name])
    return {k: 1000 * statistics.median(v) for k, v in samples.items()}


def end_to_end_fps(frames: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        simulate(SimulationRequest(out=Path(out), frames=frames, workers=workers))
        return frames / (time.perf_counter() - start)


def _tree_rss_bytes(pid: int) -> int:
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        try:
            status = Path(f"/proc/{p}/status").read_text()
            total += int(next(x for x in status.splitlines() if x.startswith("VmRSS")).split()[1])
            for task in Path(f"/proc/{p}/task").iterdir():
                stack += [int(c) for c in (task / "children").read_text().split()]
        except (FileNotFoundError, ProcessLookupError, StopIteration):
            continue
    return total * 1024


def peak_memory(frames: int) -> tuple[float, float]:
    """Peak summed RSS (GiB) of `lanemap simulate` and all its workers, and its wall time."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [
            sys.executable,
            "-m",
            "mapping_service.cli.main",
            "simulate",
            "--out",
            out,
            "--frames",
            str(frames),
            "--quiet",
        ]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
        peak = 0
        while proc.poll() is None:
            peak = max(peak, _tree_rss_bytes(proc.pid))
            time.sleep(0.1)
        if proc.returncode:
            raise SystemExit(f"simulate failed with exit code {proc.returncode}")
        return peak / 2**30, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--memory-frames", type=int, default=600)
    args = parser.parse_args()

    print(f"Renderer stages, 480x320, rural preset, median of {args.frames} frames (ms)")
    print(
        f"{'samples/pixel':>14} " + " ".join(f"{s:>8}" for s in (*STAGES, "total")) + "  frames/s"
    )
    with threadpool_limits(limits=1):
        for ss in (1, 2):
            t = stage_times(args.frames, ss)
            row = " ".join(f"{t[s]:8.1f}" for s in (*STAGES, "total"))
            print(f"{ss * ss:>14} {row}  {1000 / t['total']:8.1f}")

    print(f"\nEnd to end: lanemap simulate, {args.frames * 2} frames, 480x320 (frames/s)")
    one = end_to_end_fps(args.frames * 2, 1)
    two = end_to_end_fps(args.frames * 2, 2)
    print(f"{'workers':>8} {'frames/s':>9}")
    print(f"{1:>8} {one:9.1f}\n{2:>8} {two:9.1f}\nspeed-up with 2 workers: {two / one:.2f}x")

    if args.memory_frames:
        gib, wall = peak_memory(args.memory_frames)
        print(
            f"\nPeak memory, {args.memory_frames}-frame segment (all processes): {gib:.2f} GiB "
            f"({wall:.0f} s wall)"
        )


if __name__ == "__main__":
    main()
