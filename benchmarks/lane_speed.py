"""Lane detection speed on this machine: batch 1, the whole forward pass (the depth network,
the point cloud and both pathways of the lane network), for the ``tiny`` and ``paper``
configurations (and ``tiny384``, tiny at 384x256) with random weights (speed does not depend
on training). Decoding (score threshold and NMS) is left out: with random weights nearly every
anchor passes the threshold, which a trained network's scores do not.

Prints frames/s (median of timed runs), GFLOPs per frame (torch's FLOP counter: convolutions
and matrix products), the achieved GFLOP/s as a fraction of a large fp32 matmul's GFLOP/s
measured in the same run, and the peak resident memory.

Then the lane worker's work per detected frame with the shipped weights (or each
``--checkpoint``), end to end: decoding a frame of a real H.264 file (a 480x320 simulator clip
recorded once under benchmarks/.data/lane_speed), the network with the proposals' decoding,
the second stage, the lanes carried to the frame's bottom, and following the lanes through the
clip (``fusion.lane_tracking``, its time over the clip shared out per frame); and the network
averaged with the mirrored frame (``model.mirror_average``, off by default) instead.

    python benchmarks/lane_speed.py [--runs 20] [--threads N] [--no-end-to-end]
        [--checkpoint NAME=LANES.pt ...]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from model.depth3dlane import Depth3DLane, lane_net_config
from model.depth_net import DepthNet, metric_depth
from model.depth_training import depth_config

CLIP = Path(__file__).parent / ".data" / "lane_speed"


def matmul_gflops(n: int = 2048, runs: int = 5) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - start)
    return 2 * n**3 / statistics.median(times) / 1e9


def pipeline(name: str):
    net = Depth3DLane(lane_net_config(name)).eval()
    # Each configuration with its own depth network: ``paper`` (and ``paper_no_bev``) run the
    # Lite-Mono base at their input size, ``tiny`` and ``tiny384`` the narrow one at 256x160.
    depth_cfg = depth_config("paper" if name.startswith("paper") else "tiny")
    depth_net = DepthNet(depth_cfg.depth).eval()
    W, H = net.config.size
    K = torch.tensor([[0.8 * W, 0, W / 2], [0, 0.8 * W, H / 2], [0, 0, 1.0]])[None]
    T = torch.eye(4)[None]
    T[0, :3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    T[0, 1, 3] = 1.5
    image = torch.rand(1, 3, H, W)

    @torch.no_grad()
    def run():
        depth = metric_depth(depth_net, image, depth_cfg.size)
        return net(image, depth, K, T)

    return run


def clip_folder() -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from sim.recorder import SimulationRequest, simulate

    found = sorted(CLIP.glob("segments/*/video.mp4"))
    if not found:
        simulate(SimulationRequest(CLIP, "urban", 970, frames=60, fps=10.0))
        found = sorted(CLIP.glob("segments/*/video.mp4"))
    return found[0].parent


def end_to_end(checkpoint: Path | None, label: str) -> None:
    from fusion.lane_tracking import track_lanes
    from fusion.types import FrameLane
    from geometry.camera_file import camera_from_json
    from geometry.transforms import transform_points
    from model.lane_detector import NetworkLaneDetector
    from model.lane_extension import extended_to_frame
    from model.lane_refine import refine_lanes
    from model.segment_data import decode_video

    folder = clip_folder()
    decode_s = []
    for _ in range(3):
        start = time.perf_counter()
        frames, _, _ = decode_video(folder / "video.mp4")
        decode_s.append((time.perf_counter() - start) / len(frames))
    camera = camera_from_json(json.loads((folder / "calibration.json").read_text()), "clip")
    poses = json.loads((folder / "poses.json").read_text())["frames"]
    T = np.array([f["T_enu_from_ego"] for f in poses])
    picked = np.arange(0, len(frames), 2)  # 30 frames
    detector = NetworkLaneDetector(checkpoint, refine=False, extend=False, device="cpu")
    mirrored = NetworkLaneDetector(
        checkpoint, refine=False, extend=False, mirror=True, device="cpu"
    )
    for d in (detector, mirrored):
        d.detect(frames[0], camera.K, camera.T_cam_from_ego)  # warm-up
    network_s, mirror_s, refine_s, extend_s, found = [], [], [], [], []
    h, w = frames.shape[1:3]
    for i in picked:
        start = time.perf_counter()
        mirrored.detect(frames[i], camera.K, camera.T_cam_from_ego)
        mirror_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        lanes = detector.detect(frames[i], camera.K, camera.T_cam_from_ego)
        network_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        lanes = refine_lanes(frames[i], camera.K, camera.T_cam_from_ego, lanes)
        refine_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        lanes = extended_to_frame(lanes, camera.K, camera.T_cam_from_ego, w, h)
        extend_s.append(time.perf_counter() - start)
        found += [FrameLane(transform_points(T[i], ln.points), ln.category, ln.score, int(i))
                  for ln in lanes if len(ln.points) >= 2]  # fmt: skip
    start = time.perf_counter()
    track_lanes(found, T[:, :3, 3])
    rows = [
        ("decode one frame (H.264, 480x320)", statistics.median(decode_s)),
        ("network + proposals", statistics.median(network_s)),
        ("second stage", statistics.median(refine_s)),
        ("lanes carried to the frame's bottom", statistics.median(extend_s)),
        ("tracking (per frame, over the clip)", (time.perf_counter() - start) / len(picked)),
    ]
    total = sum(s for _, s in rows)
    net = detector.net.config
    print(f"\nend to end per detected frame, {label} ({net.name}, {len(picked)} frames)")
    print(f"{'step':<40} {'ms':>7} {'frames/s':>9}")
    for name, s in rows:
        print(f"{name:<40} {1000 * s:7.1f} {1 / s:9.2f}")
    name = "all of the above (the lane worker)"
    print(f"{name:<40} {1000 * total:7.1f} {1 / total:9.2f}")
    mirror = statistics.median(mirror_s)
    all_mirrored = total + mirror - statistics.median(network_s)
    name = "the network mirror-averaged instead"
    print(f"{name:<40} {1000 * mirror:7.1f} {1 / mirror:9.2f}   (all: {1 / all_mirrored:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--no-end-to-end", action="store_true", help="the networks' rows only")
    parser.add_argument(
        "--checkpoint", action="append", default=[], metavar="NAME=PATH",
        help="end to end with these lane weights (repeatable); default: the shipped ones",
    )  # fmt: skip
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    peak = matmul_gflops()
    print(f"torch threads {torch.get_num_threads()}; fp32 matmul 2048^3: {peak:.1f} GFLOP/s")
    print(f"{'config':<14} {'frames/s':>9} {'GFLOPs/frame':>13} {'GFLOP/s':>8} {'of matmul':>10}")
    for name in ("tiny", "tiny_no_bev", "tiny384", "paper", "paper_no_bev"):
        run = pipeline(name)
        run()  # warm-up
        with FlopCounterMode(display=False) as counter:
            run()
        gflop = counter.get_total_flops() / 1e9
        times = []
        for _ in range(args.runs if name.startswith("tiny") else max(3, args.runs // 4)):
            start = time.perf_counter()
            run()
            times.append(time.perf_counter() - start)
        t = statistics.median(times)
        rate = gflop / t
        print(f"{name:<14} {1 / t:9.2f} {gflop:13.2f} {rate:8.1f} {rate / peak:9.1%}")
    rss_gib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"peak resident memory: {rss_gib:.2f} GiB")
    if not args.no_end_to_end:
        for spec in args.checkpoint or ["shipped weights="]:
            label, _, path = spec.partition("=")
            end_to_end(Path(path) if path else None, label)


if __name__ == "__main__":
    main()
