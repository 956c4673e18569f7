"""The training loop for the depth and pose/intrinsics networks: resumable, with a progress
bar and a JSON-lines log of the losses."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.utils.data import DataLoader

from model import checkpoint
from model.depth_net import DepthNet
from model.depth_training import (
    DepthTrainingConfig,
    config_from_dict,
    config_to_dict,
    depth_config,
    self_supervised_loss,
)
from model.pose_net import PoseNet
from model.segment_data import TripletDataset, find_segments, load_segment


@dataclass
class DepthRun:
    config: DepthTrainingConfig
    depth_net: DepthNet
    pose_net: PoseNet
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LRScheduler
    epoch: int = 0
    step: int = 0


def _optimizer(cfg: DepthTrainingConfig, depth_net: DepthNet, pose_net: PoseNet):
    params = list(depth_net.parameters()) + list(pose_net.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    # The paper halves the rate after 20 of 35 epochs; the same fraction for other lengths.
    sched = torch.optim.lr_scheduler.MultiStepLR(opt, [max(1, round(cfg.epochs * 20 / 35))], 0.5)
    return opt, sched


def new_run(cfg: DepthTrainingConfig) -> DepthRun:
    depth_net, pose_net = DepthNet(cfg.depth), PoseNet(cfg.pose)
    return DepthRun(cfg, depth_net, pose_net, *_optimizer(cfg, depth_net, pose_net))


def _weights(run: DepthRun) -> dict:
    return {
        "kind": "depth",
        "config": config_to_dict(run.config),
        "depth_net": run.depth_net.state_dict(),
        "pose_net": run.pose_net.state_dict(),
        "epoch": run.epoch,
        "step": run.step,
    }


def save_run(run: DepthRun, path: Path) -> None:
    """Everything needed to resume: weights, configuration, optimiser and schedule."""
    state = {"optimizer": run.optimizer.state_dict(), "scheduler": run.scheduler.state_dict()}
    checkpoint.save(path, {**_weights(run), **state})


def export_weights(run: DepthRun, path: Path) -> None:
    """The weights and configuration alone (no optimiser state): what inference loads, a
    third of a resumable checkpoint's size."""
    checkpoint.save(path, _weights(run))


def load_run(path: Path) -> DepthRun:
    payload = checkpoint.load(path)
    if payload.get("kind") != "depth":
        raise ValueError(f"{path} is not a depth checkpoint")
    run = new_run(config_from_dict(payload["config"]))
    run.depth_net.load_state_dict(payload["depth_net"])
    run.pose_net.load_state_dict(payload["pose_net"])
    if "optimizer" in payload:
        run.optimizer.load_state_dict(payload["optimizer"])
        run.scheduler.load_state_dict(payload["scheduler"])
    run.epoch, run.step = payload.get("epoch", 0), payload.get("step", 0)
    return run


def train(
    data: Path,
    out: Path,
    config: str = "tiny",
    epochs: int | None = None,
    batch_size: int | None = None,
    resume: bool = False,
    max_steps: int | None = None,
    progress: Callable[[int, dict], None] | None = None,
) -> DepthRun:
    """Train on every segment under ``data``; checkpoint to ``out`` after each epoch (and every
    200 steps), log losses to ``out`` with the suffix ``.log.jsonl``. With ``resume`` an
    existing ``out`` is continued where it stopped."""
    run = load_run(out) if resume and Path(out).exists() else new_run(depth_config(config))
    cfg = run.config
    if epochs is not None and epochs != cfg.epochs:
        cfg = type(cfg)(**{**cfg.__dict__, "epochs": epochs})
        run.config = cfg
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    run.depth_net.to(device).train()
    run.pose_net.to(device).train()
    segments = [load_segment(f, cfg.size) for f in find_segments(data)]
    loader = DataLoader(
        TripletDataset(segments, flip=True),
        batch_size=batch_size or cfg.batch_size,
        shuffle=True,
        drop_last=True,
        generator=torch.Generator().manual_seed(0),
    )
    log = Path(str(out) + ".log.jsonl")
    with log.open("a") as log_file:
        while run.epoch < cfg.epochs:
            for batch in loader:
                batch = {k: v.to(device) for k, v in batch.items()}
                start = time.perf_counter()
                loss = self_supervised_loss(run.depth_net, run.pose_net, batch, cfg)
                run.optimizer.zero_grad(set_to_none=True)
                loss.total.backward()
                run.optimizer.step()
                run.step += 1
                record = {
                    "epoch": run.epoch,
                    "step": run.step,
                    "total_steps": cfg.epochs * len(loader),
                    "loss": loss.total.item(),
                    "photometric": loss.photometric,
                    "smoothness": loss.smoothness,
                    "gps": loss.gps,
                    "turn": loss.turn,
                    "seconds": time.perf_counter() - start,
                }
                log_file.write(json.dumps(record) + "\n")
                log_file.flush()
                if progress:
                    progress(run.step, record)
                if run.step % 200 == 0:
                    save_run(run, out)
                if max_steps is not None and run.step >= max_steps:
                    save_run(run, out)
                    return run
            run.epoch += 1
            run.scheduler.step()
            save_run(run, out)
    return run
