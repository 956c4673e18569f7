"""Depth3DLane's lane network (the paper's Fig. 2): a front-view pathway (a ResNet-18 with
dilated last stages, output stride 8), a bird's-eye-view pathway (the image back-projected with
the frozen depth network's metres, PointPillars, a ResNet-18 over the canvas), features of both
sampled along 3D anchors and concatenated, and four heads (class, x offsets, z offsets,
visibility).

The depth map comes in as an input: the depth network is trained and frozen apart
(``model.depth_trainer``) and run by the caller. Two registered configurations, built by plain
functions: ``paper`` (320x480, torchvision's ResNet-18 widths), ``tiny`` (the same
structure, narrower and smaller, for two CPU cores) and ``tiny384`` (tiny's weights at 384x256,
the input's aspect; it starts from a trained ``tiny``); each also ``..._no_bev``, the front view
alone, for the paper's ablation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch
from torch import nn
from torch.autograd.profiler import record_function

from model.anchor_features import bev_features, front_view_features
from model.lane_anchors import ANCHOR_Y, FEATURE_Y, anchor_set
from model.lane_loss import LaneHeadOutput
from model.lane_targets import CLASSES
from model.pillars import PillarFeatureNet, PillarGrid
from model.point_cloud import FEATURES, ego_point_cloud
from model.resnet import ResNet18


@dataclass(frozen=True)
class LaneNetConfig:
    name: str
    size: tuple[int, int]  # (W, H) input
    fv_widths: tuple[int, int, int, int]
    bev_widths: tuple[int, int, int, int]
    fv_dim: int  # channels per anchor point from each pathway
    bev_dim: int
    pillar_channels: int
    grid: PillarGrid
    cls_hidden: int
    reg_hidden: int
    use_bev: bool = True
    offset_aux: bool = False  # the training-only offset field (model.lane_offset_field)


#: The paper's bird's-eye view: +-20 m across, up to 80 m ahead.
PAPER_GRID = PillarGrid((-20.0, 20.0), (0.0, 80.0), (-3.0, 5.0), 0.32)


def lane_net_paper() -> LaneNetConfig:
    return LaneNetConfig(
        "paper", (480, 320), (64, 128, 256, 512), (64, 128, 256, 512), 64, 64, 64, PAPER_GRID,
        640, 64,
    )  # fmt: skip


def lane_net_tiny() -> LaneNetConfig:
    grid = replace(PAPER_GRID, pillar_m=0.64)
    return LaneNetConfig(
        "tiny", (256, 160), (16, 32, 64, 128), (16, 32, 64, 64), 32, 32, 32, grid, 128, 32,
        offset_aux=True,
    )  # fmt: skip


def lane_net_tiny384() -> LaneNetConfig:
    """``tiny`` at 384x256: a thin line that covers 1.6 px at 256 px across covers 2.4; every
    weight has tiny's shape, so a trained ``tiny`` is its starting point."""
    return replace(lane_net_tiny(), name="tiny384", size=(384, 256))


def lane_net_config(name: str) -> LaneNetConfig:
    """``paper``, ``tiny`` or ``tiny384``, each optionally ``_no_bev``."""
    base, _, variant = name.partition("_")
    builders = {"paper": lane_net_paper, "tiny": lane_net_tiny, "tiny384": lane_net_tiny384}
    if base not in builders or variant not in ("", "no_bev"):
        raise ValueError(f"unknown lane network config {name!r}; {sorted(builders)} (+ _no_bev)")
    cfg = builders[base]()
    return replace(cfg, name=name, use_bev=False) if variant else cfg


def _mlp(cin: int, hidden: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(cin, hidden), nn.ReLU6(), nn.Linear(hidden, hidden), nn.ReLU6(),
        nn.Linear(hidden, cout),
    )  # fmt: skip


class Depth3DLane(nn.Module):
    def __init__(self, cfg: LaneNetConfig):
        super().__init__()
        self.config = cfg
        anchors = anchor_set()
        x, z = anchors.points(ANCHOR_Y)
        fx, fz = anchors.points(FEATURE_Y)
        for name, value in (("anchor_x", x), ("anchor_z", z), ("feat_x", fx), ("feat_z", fz)):
            self.register_buffer(name, torch.tensor(value, dtype=torch.float32), persistent=False)
        self.register_buffer("anchor_y", torch.tensor(ANCHOR_Y, dtype=torch.float32), False)
        self.register_buffer("feat_y", torch.tensor(FEATURE_Y, dtype=torch.float32), False)
        self.fv = ResNet18(3, cfg.fv_widths, dilate=True)
        self.fv_proj = nn.Conv2d(cfg.fv_widths[-1], cfg.fv_dim, 1)
        self.offset_head = nn.Conv2d(cfg.fv_dim, 1, 1) if cfg.offset_aux else None
        per_point = cfg.fv_dim
        if cfg.use_bev:
            self.pillars = PillarFeatureNet(cfg.grid, FEATURES, cfg.pillar_channels)
            self.bev = ResNet18(cfg.pillar_channels, cfg.bev_widths, dilate=True)
            self.bev_proj = nn.Conv2d(cfg.bev_widths[-1], cfg.bev_dim, 1)
            per_point += cfg.bev_dim
        flat = per_point * len(FEATURE_Y)
        n = len(ANCHOR_Y)
        self.cls_head = _mlp(flat, cfg.cls_hidden, CLASSES)
        self.x_head = _mlp(flat, cfg.reg_hidden, n)
        self.z_head = _mlp(flat, cfg.reg_hidden, n)
        self.vis_head = _mlp(flat, cfg.reg_hidden, n)

    def forward(
        self,
        image: torch.Tensor,
        depth: torch.Tensor,
        K: torch.Tensor,
        T_cam_from_ego: torch.Tensor,
        select: torch.Tensor | None = None,
    ) -> LaneHeadOutput:
        """``image (B, 3, H, W)`` in [0, 1] at the config's size, ``depth (B, 1, H, W)``
        metres, ``K (B, 3, 3)`` at that size, ``T_cam_from_ego (B, 4, 4)``. With ``select
        (B, S)`` anchor indices (training: ``lane_targets.training_selection``) the features
        and heads are computed for those anchors only, and the outputs are ``(B, S, ...)``."""
        cfg = self.config
        H, W = image.shape[-2:]
        feat_x, feat_z = self.feat_x, self.feat_z
        if select is not None:
            feat_x, feat_z = feat_x[select], feat_z[select]
        # Named scopes for the profiler (benchmarks/lane_training_speed.py); free otherwise.
        with record_function("front view"):
            fv = self.fv_proj(self.fv((image - 0.45) / 0.225)[-1])
            args = (feat_x, self.feat_y, feat_z)
            feats = [front_view_features(fv, *args, K, T_cam_from_ego, (W, H))]
        if cfg.use_bev:
            with record_function("point cloud"):
                cloud = ego_point_cloud(image, depth, K, torch.linalg.inv(T_cam_from_ego))
            with record_function("bev"):
                bev = self.bev_proj(self.bev(self.pillars(cloud))[-1])
                g = cfg.grid
                feats.append(bev_features(bev, feat_x, self.feat_y, g.x_range, g.y_range))
        with record_function("heads"):
            per_anchor = torch.cat(feats, -1).flatten(2)  # (B, M, N_feat * C)
            return LaneHeadOutput(
                self.cls_head(per_anchor),
                self.x_head(per_anchor),
                self.z_head(per_anchor),
                self.vis_head(per_anchor),
                self.offset_head(fv) if self.offset_head is not None and self.training else None,
            )

    def trainable_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad)
