"""Torch ports of the geometric operations view synthesis needs, batched and differentiable.

The reference implementations are numpy, in ``geometry/``; tests pin these to them. Pixel
coordinates follow the image frame of ``geometry.frames`` (pixel centres at +0.5).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def so3_from_axis_angle(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(B, 3, 3)`` of axis-angle vectors ``(B, 3)`` (Rodrigues)."""
    angle = axis_angle.norm(dim=1, keepdim=True).clamp_min(1e-12)
    axis = axis_angle / angle
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], 1).view(-1, 3, 3)
    s = torch.sin(angle)[..., None]
    c = torch.cos(angle)[..., None]
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device).expand_as(skew)
    return eye + s * skew + (1 - c) * (skew @ skew)


def se3_from_axis_angle(axis_angle: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """4x4 transforms ``(B, 4, 4)`` from a rotation (axis-angle) and a translation ``(B, 3)``."""
    B = axis_angle.shape[0]
    T = torch.zeros(B, 4, 4, dtype=axis_angle.dtype, device=axis_angle.device)
    T[:, :3, :3] = so3_from_axis_angle(axis_angle)
    T[:, :3, 3] = translation
    T[:, 3, 3] = 1.0
    return T


def pixel_grid(height: int, width: int, like: torch.Tensor) -> torch.Tensor:
    """Homogeneous pixel centres ``(3, H*W)``: rows u, v, 1."""
    v, u = torch.meshgrid(
        torch.arange(height, dtype=like.dtype, device=like.device) + 0.5,
        torch.arange(width, dtype=like.dtype, device=like.device) + 0.5,
        indexing="ij",
    )
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones_like(u).reshape(-1)])


def backproject(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Camera-frame points ``(B, 3, H*W)`` of every pixel at its z-depth ``(B, 1, H, W)``."""
    B, _, H, W = depth.shape
    rays = torch.linalg.inv(K) @ pixel_grid(H, W, depth)
    return rays * depth.view(B, 1, H * W)


def project(points: torch.Tensor, K: torch.Tensor, T: torch.Tensor | None = None):
    """Pixel coordinates ``(B, N, 2)`` and depth ``(B, N)`` of points ``(B, 3, N)`` after the
    transform ``T (B, 4, 4)`` (identity when None)."""
    if T is not None:
        points = T[:, :3, :3] @ points + T[:, :3, 3:]
    h = K @ points
    z = h[:, 2]
    uv = h[:, :2] / z.clamp_min(1e-6)[:, None]
    return uv.transpose(1, 2), z


def sample(image: torch.Tensor, uv: torch.Tensor, padding: str = "border") -> torch.Tensor:
    """Bilinear samples ``(B, C, H', W')`` of ``image (B, C, H, W)`` at pixel coordinates
    ``uv (B, H', W', 2)`` (origin at the top-left pixel's corner); outside the image the
    border value is repeated (as Monodepth2 does) or, with ``padding="zeros"``, zero."""
    H, W = image.shape[-2:]
    scale = torch.tensor([2.0 / W, 2.0 / H], dtype=uv.dtype, device=uv.device)
    grid = uv * scale - 1.0
    return F.grid_sample(image, grid, mode="bilinear", padding_mode=padding, align_corners=False)


def synthesize(
    source: torch.Tensor,
    depth_target: torch.Tensor,
    K: torch.Tensor,
    T_source_from_target: torch.Tensor,
) -> torch.Tensor:
    """The target view rebuilt from ``source`` (the paper's equation 1):
    ``p_s ~ K T_t->s D_t(p_t) K^-1 p_t``, sampled bilinearly."""
    B, _, H, W = depth_target.shape
    pts = backproject(depth_target, K)
    uv, _ = project(pts, K, T_source_from_target)
    return sample(source, uv.view(B, H, W, 2))
