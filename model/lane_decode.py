"""From proposals to lanes (Anchor3DLane's inference): a proposal's score is one minus its
background probability; those above ``CONF`` are kept, their visibility thresholded at 0.5
and its gaps between the first and last visible sample filled, and a greedy 3D NMS drops any
proposal within ``NMS_M`` (mean x/z distance over the samples both see) of a better one.
What survives is reported if its score is above ``TEST_CONF``: Anchor3DLane's OpenLane
``test_conf``, applied before the predictions are written, since the official evaluator
takes every lane it is given."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

CONF = 0.2
NMS_M = 2.0
TEST_CONF = 0.5


@dataclass(frozen=True)
class DetectedLane:
    points: np.ndarray  # (n, 3) ego frame, metres, increasing y
    category: int  # OpenLane category 1..20
    score: float


def filled_visibility(vis: torch.Tensor) -> torch.Tensor:
    """``vis (K, N)`` probabilities to a mask, visible from the first to the last sample at or
    above 0.5."""
    on = vis >= 0.5
    after_first = on.cumsum(1) > 0
    before_last = on.flip(1).cumsum(1).flip(1) > 0
    return after_first & before_last


def nms(x: torch.Tensor, z: torch.Tensor, vis: torch.Tensor, score: torch.Tensor) -> list[int]:
    """Indices kept by greedy 3D NMS, best first: each kept proposal suppresses every
    lower-scored one within ``NMS_M`` of it (distances from one proposal to all the others
    at once)."""
    order = torch.argsort(score, descending=True)
    x, z, vis = x[order], z[order], vis[order]
    alive = torch.ones(len(order), dtype=torch.bool)
    kept: list[int] = []
    for i in range(len(order)):
        if not alive[i]:
            continue
        kept.append(int(order[i]))
        both = (vis[i] & vis[i + 1 :]).float()
        dist = torch.sqrt((x[i + 1 :] - x[i]) ** 2 + (z[i + 1 :] - z[i]) ** 2)
        n = both.sum(1)
        mean = (dist * both).sum(1) / n.clamp_min(1.0)
        alive[i + 1 :] &= ~((n > 0) & (mean <= NMS_M))
    return kept


def decode_lanes(
    logits: torch.Tensor, x: torch.Tensor, z: torch.Tensor, vis_logit: torch.Tensor, y: np.ndarray
) -> list[DetectedLane]:
    """One image's proposals: ``logits (M, C)``, absolute ``x, z (M, N)`` at ``y (N,)``."""
    prob = torch.softmax(logits, -1)
    score = 1.0 - prob[:, 0]
    keep = torch.nonzero(score > CONF)[:, 0]
    if len(keep) == 0:
        return []
    vis = filled_visibility(torch.sigmoid(vis_logit[keep]))
    xs, zs, s = x[keep], z[keep], score[keep]
    lanes = []
    for k in nms(xs, zs, vis, s):
        v = vis[k].cpu().numpy()
        if v.sum() < 2 or s[k] <= TEST_CONF:
            continue
        pts = np.stack([xs[k].cpu().numpy()[v], y[v], zs[k].cpu().numpy()[v]], 1)
        category = int(prob[keep[k], 1:].argmax()) + 1
        lanes.append(DetectedLane(pts, category, float(s[k])))
    return lanes
