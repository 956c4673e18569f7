"""Ground-truth lanes as training targets, and the assignment of anchors to them.

A target lane is x, z and visibility at the anchors' y samples (``model.lane_anchors``), and a
class: OpenLane's category, with right road edges (21) folded into left ones (20) as
Anchor3DLane does (the evaluator counts a predicted 20 as right for a true 21) and "unknown"
(0) into "others" (14), since class 0 is the background.

Assignment follows the paper (equation 3 and the text after it) on anchors, not proposals: the
cost of anchor j for lane i is the mean, over the lane's visible samples, of the x/z distance;
each anchor may only serve its nearest lane; each lane takes its ``POSITIVES`` cheapest
anchors as positives and ``NEGATIVES`` random others as negatives. The paper names M_pos and
M_neg per lane without values; Anchor3DLane uses 3 positives per lane and 450 negatives per
image, about 100 per lane for OpenLane's four to five lanes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from geometry.polyline import resample_at_y

CLASSES = 21  # background + OpenLane categories 1..20
POSITIVES = 3
NEGATIVES = 100
_FOLD = {21: 20, 0: 14}


@dataclass(frozen=True)
class LaneTargets:
    """One image's lanes ``(G, N)`` at the anchor y samples; ``vis`` in {0, 1}."""

    x: torch.Tensor
    z: torch.Tensor
    vis: torch.Tensor
    label: torch.Tensor  # (G,) class index 1..20


def class_of(category: int) -> int:
    return _FOLD.get(int(category), int(category))


def lane_targets(lanes: list[np.ndarray], categories: list[int], y: np.ndarray) -> LaneTargets:
    """Targets from ego-frame lanes ``(n, 3)`` (visible points only): x and z interpolated at
    ``y (N,)`` where the lane covers it (visibility 1), zero elsewhere."""
    xs, zs, vs, labels = [], [], [], []
    for pts, cat in zip(lanes, categories):
        try:
            r = resample_at_y(pts, y)
        except ValueError:  # fewer than two points at distinct y
            continue
        v = r.visible
        if not v.any():
            continue
        xs.append(np.where(v, r.x, 0.0))
        zs.append(np.where(v, r.z, 0.0))
        vs.append(v.astype(float))
        labels.append(class_of(cat))
    N = len(y)

    def tensor(rows):
        return torch.tensor(np.array(rows).reshape(-1, N), dtype=torch.float32)

    return LaneTargets(tensor(xs), tensor(zs), tensor(vs), torch.tensor(labels, dtype=torch.long))


def matching_cost(
    anchor_x: torch.Tensor, anchor_z: torch.Tensor, targets: LaneTargets
) -> torch.Tensor:
    """``(M, G)``: the paper's D(G_i, A_j) for anchors ``(M, N)``."""
    dx = anchor_x[:, None] - targets.x[None]
    dz = anchor_z[:, None] - targets.z[None]
    dist = torch.sqrt(dx**2 + dz**2)
    return (dist * targets.vis[None]).sum(-1) / targets.vis.sum(-1).clamp_min(1.0)[None]


@dataclass(frozen=True)
class Assignment:
    positive: torch.Tensor  # (P,) anchor indices
    positive_lane: torch.Tensor  # (P,) the lane each positive serves
    negative: torch.Tensor  # (Q,) anchor indices


def assign(
    anchor_x: torch.Tensor,
    anchor_z: torch.Tensor,
    targets: LaneTargets,
    generator: torch.Generator | None = None,
) -> Assignment:
    M = anchor_x.shape[0]
    G = targets.x.shape[0]
    if G == 0:
        neg = torch.randperm(M, generator=generator)[:NEGATIVES]
        empty = torch.zeros(0, dtype=torch.long)
        return Assignment(empty, empty, neg)
    cost = matching_cost(anchor_x, anchor_z, targets)
    nearest = cost.argmin(1)
    own = torch.full_like(cost, float("inf"))
    rows = torch.arange(M)
    own[rows, nearest] = cost[rows, nearest]
    pos, lane = [], []
    for i in range(G):
        k = min(POSITIVES, int(torch.isfinite(own[:, i]).sum()))
        best = torch.topk(own[:, i], k, largest=False).indices
        pos.append(best)
        lane.append(torch.full_like(best, i))
    positive = torch.cat(pos)
    is_pos = torch.zeros(M, dtype=torch.bool)
    is_pos[positive] = True
    others = torch.nonzero(~is_pos)[:, 0]
    order = torch.randperm(len(others), generator=generator)
    negative = others[order[: NEGATIVES * G]]
    return Assignment(positive, torch.cat(lane), negative)


def training_selection(assignments: list[Assignment]) -> tuple[torch.Tensor, list[Assignment]]:
    """The anchors a training step's loss reads, so the network can skip the others: ``(B,
    S)`` anchor indices per image (each image's positives, then its negatives, padded with its
    last index) and each assignment re-indexed into its image's row."""
    rows = [torch.cat([a.positive, a.negative]) for a in assignments]
    S = max(1, max(len(r) for r in rows))
    select = torch.zeros(len(rows), S, dtype=torch.long)
    local = []
    for b, (a, r) in enumerate(zip(assignments, rows)):
        if len(r):
            select[b, : len(r)] = r
            select[b, len(r) :] = r[-1]
        P = len(a.positive)
        local.append(Assignment(torch.arange(P), a.positive_lane, torch.arange(P, len(r))))
    return select, local
