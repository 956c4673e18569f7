"""The lane network run on a frame and on its left-right mirror, and the two averaged
anchor by anchor (test-time augmentation).

Training mirrors half its samples (``model.lane_augment``), so the network has learnt both
hands of the road; its errors in the two passes are partly independent. The anchor set is
symmetric: the mirror of the anchor starting at x0 with yaw w (pitch p) is the one starting
at -x0 with yaw -w (pitch p), so each proposal has a twin in the mirrored pass. Averaged per
anchor: the classes' probabilities (left/right-specific categories swapped back), the x
offsets negated back, the z offsets and the visibility logits. It costs 1.5-2 times the
network's time, and is off by default (``NetworkLaneDetector(mirror=True)``, the benchmarks'
``--mirror``): better on the simulator, worse on the two real OpenLane frames (README).
"""

from __future__ import annotations

import numpy as np
import torch

from model.lane_anchors import AnchorSet
from model.lane_augment import MIRRORED_CATEGORIES


def mirror_permutation(anchors: AnchorSet) -> np.ndarray:
    """For each anchor, the index of its mirror image in the same set."""
    key = {
        (round(x, 6), round(p, 6), round(w, 6)): i
        for i, (x, p, w) in enumerate(zip(anchors.start_x, anchors.pitch, anchors.yaw))
    }
    try:
        return np.array(
            [key[(round(-x, 6) + 0.0, round(p, 6), round(-w, 6) + 0.0)]
             for x, p, w in zip(anchors.start_x, anchors.pitch, anchors.yaw)]
        )  # fmt: skip
    except KeyError:
        raise ValueError("the anchor set is not left-right symmetric") from None


def class_permutation(n_classes: int) -> torch.Tensor:
    """Class indices with the left/right-specific categories swapped."""
    perm = torch.arange(n_classes)
    for a, b in MIRRORED_CATEGORIES.items():
        if a < n_classes and b < n_classes:
            perm[a] = b
    return perm


def averaged(logits, dx, dz, vis_logit, perm: torch.Tensor):
    """Batch items 0 (the frame) and 1 (its mirror), ``(2, M, ...)`` each, as one frame's
    ``logits`` (log of the mean probabilities), ``dx``, ``dz`` and ``vis_logit``."""
    cls = class_permutation(logits.shape[-1]).to(logits.device)
    p = torch.softmax(logits, -1)
    return (
        torch.log(0.5 * (p[0] + p[1][perm][:, cls]) + 1e-12),
        0.5 * (dx[0] - dx[1][perm]),
        0.5 * (dz[0] + dz[1][perm]),
        0.5 * (vis_logit[0] + vis_logit[1][perm]),
    )
