"""Features along 3D lane anchors: from the front view by projecting anchor points into the
image (the paper's K T_g->c), and from the bird's-eye view by their normalised ground
coordinates. Both bilinear; points outside a map, or behind the camera, read zeros
(Anchor3DLane's ``grid_sample`` with zero padding)."""

from __future__ import annotations

import torch

from model.camera_ops import project, sample

OUTSIDE_PX = -1.0e4  # where points behind the camera are sent: far outside any map


def anchor_points(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Ego-frame points ``(3, M * N)`` of anchors ``x, z (M, N)`` at forward distances
    ``y (N,)``; ``(B, 3, S * N)`` for per-image anchors ``x, z (B, S, N)``."""
    points = torch.stack([x, y.expand_as(x), z], -3)
    return points.flatten(-2)


def front_view_features(
    features: torch.Tensor,
    x: torch.Tensor,
    y: torch.Tensor,
    z: torch.Tensor,
    K: torch.Tensor,
    T_cam_from_ego: torch.Tensor,
    image_size: tuple[int, int],
) -> torch.Tensor:
    """``(B, M, N, C)`` samples of ``features (B, C, h, w)`` (a map of an image ``image_size``
    = (W, H) pixels, whose camera is ``K (B, 3, 3)``, ``T_cam_from_ego (B, 4, 4)``) at the
    image points of the anchors; ``x, z`` may also be ``(B, M, N)``, each image its own."""
    B, _, h, w = features.shape
    M, N = x.shape[-2:]
    points = anchor_points(x, y, z).to(features).expand(B, -1, -1)
    uv, depth = project(points, K, T_cam_from_ego)
    uv = torch.where(depth[..., None] > 1e-3, uv, torch.full_like(uv, OUTSIDE_PX))
    to_map = torch.tensor([w / image_size[0], h / image_size[1]], dtype=uv.dtype, device=uv.device)
    sampled = sample(features, (uv * to_map).view(B, M, N, 2), padding="zeros")
    return sampled.permute(0, 2, 3, 1)


def bev_features(
    bev: torch.Tensor,
    x: torch.Tensor,
    y: torch.Tensor,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> torch.Tensor:
    """``(B, M, N, C)`` samples of a bird's-eye-view map ``bev (B, C, ny, nx)`` (columns along
    ego x over ``x_range``, rows along ego y over ``y_range``, as PointPillars scatters) at
    the anchors' ground positions ``x (M, N)`` (or ``(B, M, N)``), ``y (N,)``."""
    B, _, ny, nx = bev.shape
    M, N = x.shape[-2:]
    u = (x - x_range[0]) / (x_range[1] - x_range[0]) * nx
    v = (y.expand_as(x) - y_range[0]) / (y_range[1] - y_range[0]) * ny
    uv = torch.stack([u, v], -1).to(bev).expand(B, M, N, 2)
    return sample(bev, uv, padding="zeros").permute(0, 2, 3, 1)
