"""Lane detection speed on this machine: batch 1, the whole forward pass (the depth network,
the point cloud and both pathways of the lane network), for the ``tiny`` and ``paper``
configurations with random weights (speed does not depend on training). Decoding (score
threshold and NMS) is left out: with random weights nearly every anchor passes the threshold,
which a trained network's scores do not.

Prints frames/s (median of timed runs), GFLOPs per frame (torch's FLOP counter: convolutions
and matrix products), the achieved GFLOP/s as a fraction of a large fp32 matmul's GFLOP/s
measured in the same run, and the peak resident memory.

    python benchmarks/lane_speed.py [--runs 20] [--threads N]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from model.depth3dlane import Depth3DLane, lane_net_config
from model.depth_net import DepthNet, depth_from_disparity
from model.depth_training import depth_config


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
    # Lite-Mono base at their input size, ``tiny`` the narrow one.
    depth_net = DepthNet(depth_config(name.removesuffix("_no_bev")).depth).eval()
    W, H = net.config.size
    K = torch.tensor([[0.8 * W, 0, W / 2], [0, 0.8 * W, H / 2], [0, 0, 1.0]])[None]
    T = torch.eye(4)[None]
    T[0, :3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    T[0, 1, 3] = 1.5
    image = torch.rand(1, 3, H, W)

    @torch.no_grad()
    def run():
        depth = depth_from_disparity(depth_net(image)[0])
        return net(image, depth, K, T)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    peak = matmul_gflops()
    print(f"torch threads {torch.get_num_threads()}; fp32 matmul 2048^3: {peak:.1f} GFLOP/s")
    print(f"{'config':<14} {'frames/s':>9} {'GFLOPs/frame':>13} {'GFLOP/s':>8} {'of matmul':>10}")
    for name in ("tiny", "tiny_no_bev", "paper", "paper_no_bev"):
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


if __name__ == "__main__":
    main()
