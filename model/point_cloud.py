"""The bird's-eye-view pathway's input: every pixel back-projected with the depth network's
metric depth into the ego frame, with its colour and image position (the paper's point cloud
P in R^(HW x 8): x, y, z, r, g, b, u, v)."""

from __future__ import annotations

import torch

from model.camera_ops import backproject, pixel_grid

FEATURES = 8


def ego_point_cloud(
    image: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, T_ego_from_cam: torch.Tensor
) -> torch.Tensor:
    """``(B, H*W, 8)``: ego-frame x, y, z (m), r, g, b (as in ``image (B, 3, H, W)``), and
    u, v of the pixel centre as fractions of the width and height (so the same network reads
    any input size). ``depth (B, 1, H, W)`` z-depth in metres, ``K (B, 3, 3)`` at this size."""
    B, _, H, W = image.shape
    cam = backproject(depth, K)  # (B, 3, H*W)
    ego = T_ego_from_cam[:, :3, :3] @ cam + T_ego_from_cam[:, :3, 3:]
    uv = pixel_grid(H, W, image)[:2] / torch.tensor([[W], [H]], dtype=image.dtype)
    colour = image.reshape(B, 3, H * W)
    return torch.cat([ego, colour, uv.expand(B, -1, -1)], 1).transpose(1, 2)
