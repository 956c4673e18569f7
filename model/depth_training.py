"""Self-supervised training of the depth and pose/intrinsics networks on video + GPS.

Loss per scale (full, 1/2, 1/4; each disparity upsampled to full size first, as Monodepth2
does): the auto-masked per-pixel minimum photometric error over the previous and next frames,
plus edge-aware smoothness weighted 1e-3 / 2^scale; averaged over scales; plus the GPS-to-scale
loss on both pairs' translations, which makes depth and motion metric, and the GPS turn loss
on both pairs' yaw (``model.losses.gps_turn``: our addition, so the pose net learns to turn,
and so K, within a CPU budget).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F

from model.camera_ops import synthesize
from model.depth_net import (
    DepthNet,
    DepthNetConfig,
    depth_from_disparity,
    lite_mono_paper,
    lite_mono_tiny,
)
from model.losses import gps_scale, gps_turn, min_reprojection, smoothness
from model.pose_net import PoseNet, PoseNetConfig, pose_net_paper, pose_net_tiny


@dataclass(frozen=True)
class DepthTrainingConfig:
    name: str
    depth: DepthNetConfig
    pose: PoseNetConfig
    size: tuple[int, int]  # (W, H) the networks see; both divisible by 32
    batch_size: int
    epochs: int
    lr: float = 1e-4
    weight_decay: float = 1e-2
    gps_weight: float = 0.5
    turn_weight: float = 0.05
    smoothness_weight: float = 1e-3


def depth_config(name: str) -> DepthTrainingConfig:
    """The registered configurations: ``paper`` (Lite-Mono base, OpenLane's schedule) and
    ``tiny`` (the same design, narrow, at 256x160, trainable on two CPU cores: a step of six
    triplets takes about 0.85 s there, against 1.9 s at 320x192)."""
    if name == "paper":
        return DepthTrainingConfig(
            "paper", lite_mono_paper(), pose_net_paper(), (480, 320), batch_size=12, epochs=35
        )
    if name == "tiny":
        return DepthTrainingConfig(
            "tiny", lite_mono_tiny(), pose_net_tiny(), (256, 160), batch_size=6, epochs=5
        )
    raise ValueError(f"unknown depth config {name!r}; choose 'paper' or 'tiny'")


def config_to_dict(cfg: DepthTrainingConfig) -> dict:
    return asdict(cfg)


def config_from_dict(d: dict) -> DepthTrainingConfig:
    return DepthTrainingConfig(
        **{
            **d,
            "depth": DepthNetConfig(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in d["depth"].items()}
            ),
            "pose": PoseNetConfig(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in d["pose"].items()}
            ),
            "size": tuple(d["size"]),
        }
    )


@dataclass
class LossBreakdown:
    total: torch.Tensor
    photometric: float
    smoothness: float
    gps: float
    turn: float


def self_supervised_loss(
    depth_net: DepthNet,
    pose_net: PoseNet,
    batch: dict[str, torch.Tensor],
    cfg: DepthTrainingConfig,
) -> LossBreakdown:
    target, prev, nxt = batch["target"], batch["prev"], batch["next"]
    H, W = target.shape[-2:]
    disps = depth_net(target)
    motion_prev = pose_net(prev, target).inverse()  # fed in time order (model.pose_net)
    motion_next = pose_net(target, nxt)
    photo_total, smooth_total = 0.0, 0.0
    for scale, disp in enumerate(disps):
        full = (
            disp
            if scale == 0
            else F.interpolate(disp, (H, W), mode="bilinear", align_corners=False)
        )
        depth = depth_from_disparity(full)
        warped = [
            synthesize(prev, depth, motion_prev.K, motion_prev.T_source_from_target),
            synthesize(nxt, depth, motion_next.K, motion_next.T_source_from_target),
        ]
        photo, _ = min_reprojection(target, warped, [prev, nxt])
        small = target if scale == 0 else F.interpolate(target, disp.shape[-2:], mode="area")
        smooth = smoothness(disp, small) * cfg.smoothness_weight / 2**scale
        photo_total = photo_total + photo
        smooth_total = smooth_total + smooth
    n = len(disps)
    gps = gps_scale(
        torch.cat([motion_prev.translation, motion_next.translation]),
        torch.cat([batch["distance_prev"], batch["distance_next"]]),
    )
    # The previous frame's pair runs backwards in time: its forward turn is minus its yaw.
    turn = gps_turn(
        torch.cat([-motion_prev.axis_angle[:, 1], motion_next.axis_angle[:, 1]]),
        torch.cat([batch["turn_prev"], batch["turn_next"]]),
    )
    total = (photo_total + smooth_total) / n + cfg.gps_weight * gps + cfg.turn_weight * turn
    return LossBreakdown(
        total,
        (photo_total / n).item(),
        (smooth_total / n).item(),
        gps.detach().item(),
        turn.detach().item(),
    )
