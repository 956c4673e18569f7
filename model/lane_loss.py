"""Depth3DLane's training losses on anchor proposals (the paper, "Prediction Heads and
Losses"): softmax focal loss on the positive and negative anchors' classes, L1 on the positive
proposals' x and z offsets weighted by the ground truth's visibility and divided by its
visible points, and L1 on the visibility, averaged over all points. Focal loss as Anchor3DLane
applies it: alpha 0.25 on every class, gamma 2, summed and divided by the positives."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from model.lane_targets import Assignment, LaneTargets, assign

ALPHA, GAMMA = 0.25, 2.0


@dataclass(frozen=True)
class LaneHeadOutput:
    """Per image and anchor: class logits ``(B, M, C)``, x/z offsets from the anchor and
    visibility logits ``(B, M, N)``."""

    logits: torch.Tensor
    dx: torch.Tensor
    dz: torch.Tensor
    vis_logit: torch.Tensor
    #: ``(B, 1, h, w)``: the front view's auxiliary offset field (``model.lane_offset_field``)
    #: where the config has it.
    fv_offset: torch.Tensor | None = None


@dataclass(frozen=True)
class LaneLossBreakdown:
    total: torch.Tensor
    classification: float
    x: float
    z: float
    visibility: float


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Summed softmax focal loss of ``logits (K, C)`` against class indices ``target (K,)``."""
    logp = F.log_softmax(logits, -1).gather(1, target[:, None])[:, 0]
    return (-ALPHA * (1 - logp.exp()) ** GAMMA * logp).sum()


def lane_loss(
    out: LaneHeadOutput,
    anchor_x: torch.Tensor,
    anchor_z: torch.Tensor,
    targets: list[LaneTargets],
    generator: torch.Generator | None = None,
    cls_weight: float = 1.0,
    assignments: list[Assignment] | None = None,
) -> LaneLossBreakdown:
    """The batch's mean loss; ``anchor_x, anchor_z (M, N)``; one ``LaneTargets`` per image.
    ``cls_weight`` scales the focal term in the total (Anchor3DLane weighs every term 1; the
    breakdown's parts are unweighted).

    With ``assignments`` (one per image, made beforehand), the outputs and the anchors
    ``(B, S, N)`` are those of ``lane_targets.training_selection``: only the anchors the loss
    reads."""
    parts = {"cls": [], "x": [], "z": [], "vis": []}
    for b, tg in enumerate(targets):
        if assignments is None:
            a, ax, az = assign(anchor_x, anchor_z, tg, generator), anchor_x, anchor_z
        else:
            a, ax, az = assignments[b], anchor_x[b], anchor_z[b]
        idx = torch.cat([a.positive, a.negative])
        labels = torch.cat([tg.label[a.positive_lane], torch.zeros_like(a.negative)])
        n_pos = max(1, len(a.positive))
        parts["cls"].append(focal_loss(out.logits[b, idx], labels) / n_pos)
        if len(a.positive) == 0:
            continue
        vis = tg.vis[a.positive_lane]
        x = ax[a.positive] + out.dx[b, a.positive]
        z = az[a.positive] + out.dz[b, a.positive]
        visible = vis.sum().clamp_min(1.0)
        parts["x"].append(((x - tg.x[a.positive_lane]).abs() * vis).sum() / visible)
        parts["z"].append(((z - tg.z[a.positive_lane]).abs() * vis).sum() / visible)
        parts["vis"].append((torch.sigmoid(out.vis_logit[b, a.positive]) - vis).abs().mean())
    B = len(targets)
    mean = {k: torch.stack(v).sum() / B if v else out.dx.sum() * 0.0 for k, v in parts.items()}
    total = cls_weight * mean["cls"] + mean["x"] + mean["z"] + mean["vis"]
    return LaneLossBreakdown(total, *(float(mean[k].detach()) for k in ("cls", "x", "z", "vis")))
