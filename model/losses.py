"""Self-supervised losses of Monodepth2 / Lite-Mono, plus the GPS-to-scale and GPS turn
losses.

Shapes: images ``(B, 3, H, W)`` in [0, 1], disparities ``(B, 1, H, W)``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

SSIM_WEIGHT = 0.85
C1, C2 = 0.01**2, 0.03**2
TURN_SCALE_RAD = 0.01  # a turn error of this size costs as much as a 100 % scale error


def ssim_distance(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``clamp((1 - SSIM) / 2, 0, 1)`` per pixel and channel, 3x3 windows, reflection padding."""
    x, y = F.pad(x, (1, 1, 1, 1), mode="reflect"), F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y = F.avg_pool2d(x, 3, 1), F.avg_pool2d(y, 3, 1)
    sxx = F.avg_pool2d(x * x, 3, 1) - mu_x**2
    syy = F.avg_pool2d(y * y, 3, 1) - mu_y**2
    sxy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    num = (2 * mu_x * mu_y + C1) * (2 * sxy + C2)
    den = (mu_x**2 + mu_y**2 + C1) * (sxx + syy + C2)
    return torch.clamp((1 - num / den) / 2, 0, 1)


def photometric_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``0.85 SSIM + 0.15 L1``, averaged over channels: ``(B, 1, H, W)``."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    ssim = ssim_distance(pred, target).mean(1, keepdim=True)
    return SSIM_WEIGHT * ssim + (1 - SSIM_WEIGHT) * l1


def min_reprojection(
    target: torch.Tensor, warped: list[torch.Tensor], sources: list[torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum photometric error over the source views, auto-masked: pixels where an
    unwarped source already matches better (a static camera, or something moving with it) are
    left out. Returns the mean loss and the mask of pixels that counted."""
    reprojection = torch.cat([photometric_error(w, target) for w in warped], 1)
    identity = torch.cat([photometric_error(s, target) for s in sources], 1)
    identity = identity + torch.randn_like(identity) * 1e-5  # break ties
    combined = torch.cat([identity, reprojection], 1)
    best, idx = combined.min(1)
    counted = idx >= identity.shape[1]
    return best.mean(), counted


def smoothness(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of the mean-normalised disparity."""
    d = disp / (disp.mean(dim=(2, 3), keepdim=True) + 1e-7)
    dx = (d[..., :, 1:] - d[..., :, :-1]).abs()
    dy = (d[..., 1:, :] - d[..., :-1, :]).abs()
    ix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    iy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    return (dx * torch.exp(-ix)).mean() + (dy * torch.exp(-iy)).mean()


def gps_scale(translation: torch.Tensor, gps_distance: torch.Tensor) -> torch.Tensor:
    """GPS-to-scale (Chawla et al.): ``mean((|t_pred| / |t_gps| - 1)^2)`` over frame pairs that
    drove ``gps_distance (B,)`` metres.

    G2S's code divides the other way (|t_gps| / |t_pred|); with the pose net's translations
    starting near zero that ratio is in the thousands and its gradient swamps the photometric
    terms. This ratio has the same minimum (metric translations) and stays bounded.
    """
    ratio = translation.norm(dim=1) / gps_distance.clamp_min(1e-3)
    return ((ratio - 1.0) ** 2).mean()


def gps_turn(yaw: torch.Tensor, gps_turn_rad: torch.Tensor) -> torch.Tensor:
    """``mean(((yaw - turn) / 0.01 rad)^2)`` over the frame pairs whose GPS track has a course:
    the predicted rotation about the camera's vertical axis (positive turning left, in the
    forward direction of the pair) against the turn of the receiver's course over ground.

    Ours, not the paper's: with OpenLane-scale training the photometric loss alone teaches
    the pose net to turn; on a two-core budget its yaw stayed near zero (max 0.001 rad
    against true turns of 0.03 after 1000 steps), and without turns there is no focal length
    to learn. The course is in every upload's GPS, like the distances of the G2S loss."""
    known = torch.isfinite(gps_turn_rad)
    if not known.any():
        return yaw.sum() * 0.0
    err = (yaw[known] - gps_turn_rad[known]) / TURN_SCALE_RAD
    return (err**2).mean()
