"""Where a lane-training step's time goes, on this machine: samples per second for each
configuration, and the median seconds of each part of a step (the data loader with its
augmentation; the forward pass with its loss, and its front view, point cloud, bird's-eye view
and heads from the profiler's named scopes; the offset field; backward; the optimizer step).
Each config is measured twice in the same run: its heads over every anchor, and over only the
anchors the loss reads (``LaneTrainingConfig.selected_anchors``, the trainer's default).

The data are a small simulated world recorded at the start (two segments), through the same
dataset, loader, loss and optimizer as ``lanemap train lanes`` (``model.lane_trainer``).

    python benchmarks/lane_training_speed.py [--steps 12] [--configs tiny,tiny_no_bev]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile
from torch.utils.data import DataLoader

sys.path[:0] = [str(Path(__file__).resolve().parents[1])]

from model.checkpoint import DEFAULT_DEPTH_CHECKPOINT  # noqa: E402
from model.depth_trainer import load_run as load_depth_run  # noqa: E402
from model.lane_anchors import ANCHOR_Y  # noqa: E402
from model.lane_augment import Augmentation  # noqa: E402
from model.lane_data import LaneDataset, collate, simulator_samples  # noqa: E402
from model.lane_offset_field import offset_field_loss  # noqa: E402
from model.lane_trainer import forward_and_loss, lane_training_config, new_run  # noqa: E402
from sim.recorder import SimulationRequest, simulate  # noqa: E402

SCOPES = ("front view", "point cloud", "bev", "heads")


def one_step(run, cfg, inputs, targets, generator, timings: dict) -> None:
    started = time.perf_counter()
    outputs, loss = forward_and_loss(run.net, inputs, targets, generator, cfg)
    forward = time.perf_counter()
    total = loss.total
    if outputs.fv_offset is not None:
        scale = inputs["image"].shape[-1] / outputs.fv_offset.shape[-1]
        aux = offset_field_loss(outputs.fv_offset, inputs["K"], inputs["T_cam_from_ego"],
                                targets, ANCHOR_Y, scale)  # fmt: skip
        total = total + cfg.offset_weight * aux
    lossed = time.perf_counter()
    run.optimizer.zero_grad(set_to_none=True)
    total.backward()
    backward = time.perf_counter()
    run.optimizer.step()
    done = time.perf_counter()
    for name, t in (("forward", forward - started), ("offset field", lossed - forward),
                    ("backward", backward - lossed), ("optimizer", done - backward)):  # fmt: skip
        timings.setdefault(name, []).append(t)


def scope_shares(run, cfg, inputs, targets, generator) -> dict[str, float]:
    """The named scopes as fractions of the forward pass with its loss, from one profiled
    step."""
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        forward_and_loss(run.net, inputs, targets, generator, cfg)
        whole = time.perf_counter() - t0
    events = {e.key: e.cpu_time_total / 1e6 for e in prof.key_averages() if e.key in SCOPES}
    return {k: v / whole for k, v in events.items()}


def measure(config: str, selected: bool, data: Path, steps: int) -> dict:
    cfg = replace(lane_training_config(config), selected_anchors=selected)
    torch.manual_seed(0)
    run = new_run(cfg)
    run.net.train()
    depth_net = load_depth_run(DEFAULT_DEPTH_CHECKPOINT).depth_net
    samples = simulator_samples(data, run.net.config.size, cfg.every)
    dataset = LaneDataset(samples, depth_net, augment=Augmentation() if cfg.augment else None)
    loader = DataLoader(dataset, batch_size=cfg.batch_size, shuffle=True, drop_last=True,
                        collate_fn=collate, generator=torch.Generator().manual_seed(0))  # fmt: skip
    generator = torch.Generator().manual_seed(0)
    timings: dict[str, list[float]] = {}
    batches, step, started = iter(loader), 0, None
    while step < steps + 2:  # two warm-up steps
        t0 = time.perf_counter()
        try:
            inputs, targets = next(batches)
        except StopIteration:
            batches = iter(loader)
            continue
        if step == 2:
            timings, started = {}, time.perf_counter()
        timings.setdefault("data", []).append(time.perf_counter() - t0)
        one_step(run, cfg, inputs, targets, generator, timings)
        step += 1
    elapsed = time.perf_counter() - started
    shares = scope_shares(run, cfg, inputs, targets, generator)
    medians = {k: statistics.median(v) for k, v in timings.items()}
    return {"samples/s": steps * cfg.batch_size / elapsed, "batch": cfg.batch_size,
            "medians": medians, "shares": shares}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=12, help="timed steps per config (12)")
    parser.add_argument("--configs", default="tiny,tiny_no_bev", help="comma-separated")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        simulate(SimulationRequest(Path(tmp), "rural", 7, segments=2, frames=24))
        rows = {}
        for c in args.configs.split(","):
            for selected in (False, True):
                name = f"{c}, {'selected anchors' if selected else 'all anchors'}"
                rows[name] = measure(c, selected, Path(tmp), args.steps)
    print(f"torch threads {torch.get_num_threads()}; medians of {args.steps} steps, one run")
    parts = ["data", "forward", *SCOPES, "offset field", "backward", "optimizer"]
    print("| config | samples/s | batch | " + " | ".join(f"{p} (s)" for p in parts) + " |")
    print("|---" * (len(parts) + 3) + "|")
    for name, r in rows.items():
        forward = r["medians"]["forward"]
        cells = [r["medians"].get(p, forward * r["shares"].get(p, 0.0)) for p in parts]
        print(f"| {name} | {r['samples/s']:.1f} | {r['batch']} | "
              + " | ".join(f"{c:.3f}" for c in cells) + " |")  # fmt: skip
    print("(forward: the network with its loss and, for selected anchors, the assignment; front")
    print(" view, point cloud, bev and heads: the profiler's shares of it)")


if __name__ == "__main__":
    main()
