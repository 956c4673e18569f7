"""An auxiliary training target for the front-view pathway (not in the paper): for every cell
of the stride-8 feature map, the signed horizontal distance in cells to the nearest
ground-truth lane crossing that cell's row, where one lies within ``REACH`` cells.

Why: the x-offset head must read from features sampled at an anchor how far a lane lies from
it, a skill the paper's networks bring from ImageNet weights. Trained from random weights on
two CPU cores, a narrow front view did not learn it from the few positive anchors alone
(model/checkpoints/README.md). This field asks every cell near a lane for exactly that
distance. ``LaneNetConfig.offset_aux`` adds its one 1x1 convolution; inference ignores it.
"""

from __future__ import annotations

import numpy as np
import torch

from geometry.camera import project_with, projection_image_from_ego
from model.lane_targets import LaneTargets

REACH = 4.0  # cells either side of a lane where the distance is taught


def lane_crossings(
    targets: LaneTargets, K: np.ndarray, T_cam_from_ego: np.ndarray, y: np.ndarray, stride: int
) -> list[np.ndarray]:
    """Per lane, the ``(k, 2)`` map positions (column, row; cell centres at +0.5) of its
    visible samples in front of the camera."""
    P = projection_image_from_ego(K, T_cam_from_ego)
    out = []
    for x, z, v in zip(targets.x.cpu().numpy(), targets.z.cpu().numpy(), targets.vis.cpu().numpy()):
        on = v > 0
        uv, depth = project_with(P, np.stack([x[on], y[on], z[on]], 1))
        out.append(uv[depth > 0.5] / stride)
    return out


def offset_field(crossings: list[np.ndarray], h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """``target (h, w)`` cells to the nearest crossing in the row and ``valid (h, w)``."""
    rows = np.arange(h) + 0.5
    nearest = np.full((h, w), np.inf)
    centres = np.arange(w) + 0.5
    for uv in crossings:
        if len(uv) < 2:
            continue
        order = np.argsort(uv[:, 1])
        u, v = uv[order, 0], uv[order, 1]
        inside = (rows >= v[0]) & (rows <= v[-1])
        if not inside.any():
            continue
        cross = np.interp(rows[inside], v, u)  # the lane's column on each row it spans
        d = cross[:, None] - centres[None]
        sub = nearest[inside]
        nearer = np.abs(d) < np.abs(sub)
        nearest[inside] = np.where(nearer, d, sub)
    valid = np.abs(nearest) <= REACH
    return np.where(valid, nearest, 0.0), valid


def offset_field_loss(
    pred: torch.Tensor,
    K: torch.Tensor,
    T_cam_from_ego: torch.Tensor,
    targets: list[LaneTargets],
    y: np.ndarray,
    stride: int,
) -> torch.Tensor:
    """Mean L1 over the valid cells of ``pred (B, 1, h, w)`` (cells) against the field."""
    B, _, h, w = pred.shape
    fields, masks = [], []
    for b in range(B):
        Kb, Tb = K[b].detach().cpu().numpy(), T_cam_from_ego[b].detach().cpu().numpy()
        c = lane_crossings(targets[b], Kb, Tb, y, stride)
        f, m = offset_field(c, h, w)
        fields.append(f)
        masks.append(m)
    target = torch.tensor(np.array(fields), dtype=pred.dtype, device=pred.device)[:, None]
    valid = torch.tensor(np.array(masks), device=pred.device)[:, None]
    if not valid.any():
        return pred.sum() * 0.0
    return (pred - target).abs()[valid].mean()
