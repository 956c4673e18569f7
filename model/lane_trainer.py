"""The training loop for Depth3DLane's lane network, the depth network frozen (the paper,
"Implementation Details"): Adam at 2e-4, cosine annealing to 2e-5 in cycles of 3 epochs whose
peak decays by 0.95 per cycle, batch 6. Resumable, with a progress callback and a JSON-lines
log of the losses."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch.utils.data import DataLoader

from model import checkpoint
from model.checkpoint import DEFAULT_DEPTH_CHECKPOINT
from model.depth3dlane import Depth3DLane, lane_net_config
from model.depth_trainer import load_run as load_depth_run
from model.lane_anchors import ANCHOR_Y
from model.lane_augment import Augmentation
from model.lane_data import LaneDataset, collate, simulator_samples
from model.lane_loss import lane_loss
from model.lane_offset_field import offset_field_loss
from model.lane_targets import assign, training_selection


@dataclass(frozen=True)
class LaneTrainingConfig:
    net: str  # a registered lane network config: paper, tiny, paper_no_bev, tiny_no_bev
    epochs: int
    batch_size: int = 6
    lr: float = 2e-4
    min_lr: float = 2e-5
    cycle_epochs: int = 3
    cycle_decay: float = 0.95
    every: int = 1  # train on every n-th frame of the segments
    #: The focal term's weight in the total. The classes' gradient reaches the shared trunk
    #: from every sampled anchor, the offsets' from the few positives: a narrow trunk trained
    #: from scratch then learns the classes and not the offsets (twelve frames, 90 steps at
    #: 1e-3: x error 0.53 m with weight 1, 0.40 with 0.1, 0.30 with 0.01, 0.12 with the x term
    #: alone). The class head itself sees only this term, so Adam's steps there do not shrink.
    cls_weight: float = 1.0
    offset_weight: float = 1.0  # the auxiliary offset field's, where the net has one
    #: Features and heads only for the anchors the loss reads (the positives and sampled
    #: negatives, ``lane_targets.training_selection``): the same loss and gradients, a
    #: cheaper step (benchmarks/lane_training_speed.py).
    selected_anchors: bool = True
    augment: bool = True  # mirror and photometric jitter (``model.lane_augment``)


def lane_training_config(net: str) -> LaneTrainingConfig:
    """The paper's schedule for ``paper`` (25 epochs from ImageNet weights). The CPU-sized
    nets start from random weights and get under an hour on two cores: two cycles (six epochs)
    of every second frame (neighbouring frames are nearly the same picture) at five times
    the rate, 1e-3 to 1e-4 (on twelve frames, 150 steps at 1e-3 fitted the classes and z
    twice as far as 2e-4), the focal term weighted 0.01 (``cls_weight``); see
    model/checkpoints/README.md."""
    if net.startswith("paper"):
        return LaneTrainingConfig(net, epochs=25)
    return LaneTrainingConfig(net, epochs=6, lr=1e-3, min_lr=1e-4, every=2, cls_weight=0.01)


def learning_rate_factor(cfg: LaneTrainingConfig, step: int, steps_per_epoch: int) -> float:
    """The rate at ``step`` as a fraction of ``cfg.lr``."""
    cycle_steps = cfg.cycle_epochs * steps_per_epoch
    cycle, within = divmod(step, cycle_steps)
    peak = cfg.lr * cfg.cycle_decay**cycle
    lr = cfg.min_lr + (peak - cfg.min_lr) * 0.5 * (1 + math.cos(math.pi * within / cycle_steps))
    return lr / cfg.lr


@dataclass
class LaneRun:
    config: LaneTrainingConfig
    net: Depth3DLane
    optimizer: torch.optim.Optimizer
    epoch: int = 0
    step: int = 0


def new_run(cfg: LaneTrainingConfig) -> LaneRun:
    net = Depth3DLane(lane_net_config(cfg.net))
    return LaneRun(cfg, net, torch.optim.Adam(net.parameters(), lr=cfg.lr))


def _weights(run: LaneRun) -> dict:
    return {
        "kind": "lanes",
        "config": asdict(run.config),
        "net": run.net.state_dict(),
        "epoch": run.epoch,
        "step": run.step,
    }


def save_run(run: LaneRun, path: Path) -> None:
    checkpoint.save(path, {**_weights(run), "optimizer": run.optimizer.state_dict()})


def export_weights(run: LaneRun, path: Path) -> None:
    checkpoint.save(path, _weights(run))


def load_run(path: Path) -> LaneRun:
    payload = checkpoint.load(path)
    if payload.get("kind") != "lanes":
        raise ValueError(f"{path} is not a lane network checkpoint")
    run = new_run(LaneTrainingConfig(**payload["config"]))
    run.net.load_state_dict(payload["net"])
    if "optimizer" in payload:
        run.optimizer.load_state_dict(payload["optimizer"])
    run.epoch, run.step = payload.get("epoch", 0), payload.get("step", 0)
    return run


def forward_and_loss(net: Depth3DLane, inputs: dict, targets, generator, cfg: LaneTrainingConfig):
    """One training forward pass and its loss (all anchors, or only those the loss reads)."""
    if not cfg.selected_anchors:
        outputs = net(**inputs)
        loss = lane_loss(outputs, net.anchor_x, net.anchor_z, targets, generator, cfg.cls_weight)
        return outputs, loss
    assignments = [assign(net.anchor_x, net.anchor_z, tg, generator) for tg in targets]
    select, local = training_selection(assignments)
    outputs = net(**inputs, select=select)
    ax, az = net.anchor_x[select], net.anchor_z[select]
    return outputs, lane_loss(outputs, ax, az, targets, None, cfg.cls_weight, local)


def train(
    data: Path,
    out: Path,
    config: str = "tiny",
    depth_checkpoint: Path | None = None,
    epochs: int | None = None,
    batch_size: int | None = None,
    resume: bool = False,
    max_steps: int | None = None,
    progress: Callable[[int, dict], None] | None = None,
    init: Path | None = None,
    every: int | None = None,
    lr: float | None = None,
) -> LaneRun:
    """Train on the frames of every segment under ``data`` (with ``lanes/`` ground truth);
    checkpoint to ``out`` after each epoch and every 200 steps; log to ``out``.log.jsonl.
    ``init``: a new run (its own schedule from step 0) starting from these weights; ``lr``
    its schedule's peak rate, the floor a tenth of it (a fine-tune from trained weights
    wants less than the rate that trains from random ones)."""
    if resume and Path(out).exists():
        run = load_run(out)
    else:
        run = new_run(lane_training_config(config))
        if init is not None:
            start = load_run(init)
            theirs, ours = start.net.state_dict(), run.net.state_dict()
            if {k: v.shape for k, v in theirs.items()} != {k: v.shape for k, v in ours.items()}:
                raise ValueError(f"{init} is a {start.config.net} network, not {config}")
            run.net.load_state_dict(theirs)
    cfg = run.config
    given = {"epochs": epochs, "batch_size": batch_size, "every": every}
    if lr is not None:
        given |= {"lr": lr, "min_lr": lr / 10}
    given = {k: v for k, v in given.items() if v is not None}
    if given:
        cfg = run.config = LaneTrainingConfig(**{**asdict(cfg), **given})
    depth_run = load_depth_run(depth_checkpoint or DEFAULT_DEPTH_CHECKPOINT)
    samples = simulator_samples(Path(data), run.net.config.size, cfg.every)
    dataset = LaneDataset(samples, depth_run.depth_net, seed=run.step,
                          augment=Augmentation() if cfg.augment else None,
                          depth_size=depth_run.config.size)  # fmt: skip
    loader = DataLoader(
        dataset, batch_size=cfg.batch_size, shuffle=True, drop_last=True, collate_fn=collate,
        generator=torch.Generator().manual_seed(run.epoch),
    )  # fmt: skip
    steps_per_epoch = max(1, len(loader))
    run.net.train()
    generator = torch.Generator().manual_seed(run.step)
    with Path(str(out) + ".log.jsonl").open("a") as log:
        while run.epoch < cfg.epochs:
            for inputs, targets in loader:
                start = time.perf_counter()
                for group in run.optimizer.param_groups:
                    group["lr"] = cfg.lr * learning_rate_factor(cfg, run.step, steps_per_epoch)
                outputs, loss = forward_and_loss(run.net, inputs, targets, generator, cfg)
                total, offset = loss.total, 0.0
                if outputs.fv_offset is not None:
                    aux = offset_field_loss(
                        outputs.fv_offset, inputs["K"], inputs["T_cam_from_ego"], targets,
                        ANCHOR_Y, inputs["image"].shape[-1] / outputs.fv_offset.shape[-1],
                    )  # fmt: skip
                    total, offset = total + cfg.offset_weight * aux, float(aux.detach())
                run.optimizer.zero_grad(set_to_none=True)
                total.backward()
                run.optimizer.step()
                run.step += 1
                record = {
                    "epoch": run.epoch,
                    "step": run.step,
                    "total_steps": cfg.epochs * steps_per_epoch,
                    "loss": float(total.detach()),
                    "classification": loss.classification,
                    "x": loss.x,
                    "z": loss.z,
                    "visibility": loss.visibility,
                    "offset_field": offset,
                    "lr": run.optimizer.param_groups[0]["lr"],
                    "seconds": time.perf_counter() - start,
                }
                log.write(json.dumps(record) + "\n")
                log.flush()
                if progress:
                    progress(run.step, record)
                if run.step % 200 == 0 or (max_steps is not None and run.step >= max_steps):
                    save_run(run, out)
                if max_steps is not None and run.step >= max_steps:
                    return run
            run.epoch += 1
            save_run(run, out)
    return run
