"""The OpenLane 3D lane metric, following the official evaluator's rules exactly
(``eval/LANE_evaluation/lane3d/eval_3D_lane.py``; see ``../shared/reference/model-anchors.md``
§3.3 for each rule and where the evaluator's README and code disagree).

Lanes are ``(n, 3)`` points in the ego frame (x right, y forward, z up, metres), sorted by y
for predictions. Per frame: ground-truth points not visible are dropped, lanes are kept where
they reach into y = 3..102 m and then cut to -10 < x < 10 and 0 < y < 200; both sides are
resampled at the 100 y samples; a ground-truth/prediction pair costs the sum over samples of
the x/z distance (0 where neither is visible, 1.5 where only one is), rounded down to an
integer as the evaluator's min-cost flow needs; the assignment of least total cost is taken
(scipy's rectangular assignment, which gives the min-cost flow's answer), and a pair is a
match when its cost is below 1.5 x 100. A match counts for recall (precision) when at least
75 % of the ground truth's (prediction's) visible samples lie within 1.5 m.

The evaluator's small epsilons (+1e-6 in each ratio) are kept, so the numbers agree to the
last digit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from geometry.polyline import resample_at_y

Y_SAMPLES = np.linspace(3, 103, 100, endpoint=False)  # y = 3, 4, ..., 102 m
X_MIN, X_MAX = -10.0, 10.0
DIST_TH = 1.5  # metres
RATIO_TH = 0.75
NEAR = int(np.nonzero(Y_SAMPLES > 40)[0][0])  # samples 0..37 (y <= 40 m) are near
SAME_CATEGORY = {(20, 21)}  # (predicted, true) pairs the evaluator also counts as right


@dataclass(frozen=True)
class Lane:
    points: np.ndarray  # (n, 3) ego frame, metres
    category: int


@dataclass
class FrameScore:
    """One frame's counts and the per-match errors (-1 where a range had no shared sample)."""

    recall_hits: int = 0
    precision_hits: int = 0
    category_hits: int = 0
    gt_lanes: int = 0
    pred_lanes: int = 0
    matches: int = 0
    errors: dict[str, list[float]] = field(
        default_factory=lambda: {k: [] for k in ("x_near", "x_far", "z_near", "z_far")}
    )


def _in_sample_range(points: np.ndarray) -> bool:
    return points[0, 1] < Y_SAMPLES[-1] and points[-1, 1] > Y_SAMPLES[0]


def _cut(points: np.ndarray) -> np.ndarray:
    keep = (points[:, 1] > 0) & (points[:, 1] < 200) & (points[:, 0] > X_MIN)
    return points[keep & (points[:, 0] < X_MAX)]


def _kept(lanes: list[Lane]) -> list[Lane]:
    """The lanes that reach the sampled range, cut to the x range, with two points left."""
    lanes = [Lane(_cut(ln.points), ln.category) for ln in lanes if _in_sample_range(ln.points)]
    return [ln for ln in lanes if len(ln.points) > 1]


def _resampled(lanes: list[Lane]) -> tuple[list[np.ndarray], np.ndarray, list[int]]:
    """x, z at the y samples ``(100, 2)`` per lane, the visibility ``(L, 100)`` and the
    categories, of the lanes with at least two visible samples."""
    xz, vis, cats = [], [], []
    for ln in lanes:
        try:
            r = resample_at_y(ln.points, Y_SAMPLES)
        except ValueError:  # all its points at one y
            continue
        v = r.visible & (r.x >= X_MIN) & (r.x <= X_MAX)
        if v.sum() > 1:
            xz.append(np.stack([r.x, r.z], 1))
            vis.append(v)
            cats.append(ln.category)
    return xz, np.array(vis, dtype=bool).reshape(-1, len(Y_SAMPLES)), cats


def _range_error(d: np.ndarray, both: np.ndarray) -> float:
    return float((d * both).sum() / both.sum()) if both.any() else -1.0


def score_frame(gt: list[Lane], pred: list[Lane]) -> FrameScore:
    """``gt``: lanes with only their visible points; ``pred``: lanes sorted by y."""
    gt = [ln for ln in gt if len(ln.points) > 1]
    gt_xz, gt_vis, gt_cat = _resampled(_kept(gt))
    pr_xz, pr_vis, pr_cat = _resampled(_kept(pred))
    out = FrameScore(gt_lanes=len(gt_xz), pred_lanes=len(pr_xz))
    if not gt_xz or not pr_xz:
        return out
    shape = (len(gt_xz), len(pr_xz))
    cost, hits = np.zeros(shape, dtype=np.int64), np.zeros(shape)
    err = {k: np.full(shape, -1.0) for k in out.errors}
    for i, (g, gv) in enumerate(zip(gt_xz, gt_vis)):
        for j, (p, pv) in enumerate(zip(pr_xz, pr_vis)):
            dx, dz = np.abs(g[:, 0] - p[:, 0]), np.abs(g[:, 1] - p[:, 1])
            both, neither = gv & pv, ~gv & ~pv
            dist = np.where(both, np.hypot(dx, dz), DIST_TH)
            dist[neither] = 0.0
            hits[i, j] = (dist < DIST_TH).sum() - neither.sum()
            total = dist.sum()
            cost[i, j] = 1 if 0 < total < 1 else int(total)
            err["x_near"][i, j] = _range_error(dx[:NEAR], both[:NEAR])
            err["x_far"][i, j] = _range_error(dx[NEAR:], both[NEAR:])
            err["z_near"][i, j] = _range_error(dz[:NEAR], both[:NEAR])
            err["z_far"][i, j] = _range_error(dz[NEAR:], both[NEAR:])
    for i, j in zip(*linear_sum_assignment(cost)):
        if cost[i, j] >= DIST_TH * len(Y_SAMPLES):
            continue
        out.matches += 1
        out.recall_hits += hits[i, j] / gt_vis[i].sum() >= RATIO_TH
        out.precision_hits += hits[i, j] / pr_vis[j].sum() >= RATIO_TH
        out.category_hits += pr_cat[j] == gt_cat[i] or (pr_cat[j], gt_cat[i]) in SAME_CATEGORY
        for k in out.errors:
            out.errors[k].append(float(err[k][i, j]))
    return out


@dataclass(frozen=True)
class OpenLaneScores:
    f1: float
    recall: float
    precision: float
    category_accuracy: float
    x_error_near: float  # metres, mean over matches with shared samples in the range
    x_error_far: float
    z_error_near: float
    z_error_far: float
    frames: int


def aggregate(scores: list[FrameScore]) -> OpenLaneScores:
    """The dataset's numbers from its frames' (ratios with the evaluator's +1e-6)."""

    def total(name: str) -> float:
        return float(sum(getattr(s, name) for s in scores))

    recall = total("recall_hits") / (total("gt_lanes") + 1e-6)
    precision = total("precision_hits") / (total("pred_lanes") + 1e-6)
    category = total("category_hits") / (total("matches") + 1e-6)

    def mean_error(key: str) -> float:
        e = np.array([v for s in scores for v in s.errors[key]], dtype=float)
        e = e[e > -1 + 1e-6]
        return float(e.mean()) if len(e) else float("nan")

    return OpenLaneScores(
        f1=2 * recall * precision / (recall + precision + 1e-6),
        recall=recall,
        precision=precision,
        category_accuracy=category,
        x_error_near=mean_error("x_near"),
        x_error_far=mean_error("x_far"),
        z_error_near=mean_error("z_near"),
        z_error_far=mean_error("z_far"),
        frames=len(scores),
    )
