"""A frame pair's focal length by photometric search: the focal length at which the target
frame is best rebuilt from the source with the networks' depth and motion (the training loss's
view synthesis and photometric error, minimised over f alone).

With depth and motion fixed, a turn of r_z moves the image by about f * r_z pixels whatever
the depth, while forward motion expands it independently of f; so the error has a clear
minimum in f exactly when the pair turns, and is flat (the estimate uninformative) when it
does not: the behaviour the paper's per-segment ReLU fit expects of its per-frame estimates.
The pose net's own intrinsics head is trained by the same loss but, on a CPU budget, learns
little more than the training set's mean focal length (see benchmarks/calibration.py).
"""

from __future__ import annotations

import math

import torch

from model.camera_ops import synthesize
from model.losses import photometric_error

COARSE = 17  # focal lengths from MIN_F to MAX_F times the width, evenly in log f
FINE = 9  # then across one coarse step either side of the best
MIN_F, MAX_F = 0.3, 2.0
BORDER = 0.1  # fraction of the width left out each side: a turn shifts the view sideways


def _errors(target, source, depth, K, T, aspect, focals: torch.Tensor) -> torch.Tensor:
    """Photometric error ``(B, M)`` of rebuilding ``target`` with each of ``focals (B, M)``."""
    W = target.shape[-1]
    lo, hi = int(BORDER * W), W - int(BORDER * W)
    errs = []
    for m in range(focals.shape[1]):
        Km = K.clone()
        Km[:, 0, 0] = focals[:, m]
        Km[:, 1, 1] = focals[:, m] * aspect
        err = photometric_error(synthesize(source, depth, Km, T), target)[..., lo:hi]
        errs.append(err.mean(dim=(1, 2, 3)))
    return torch.stack(errs, 1)


@torch.no_grad()
def photometric_focal(
    target: torch.Tensor,
    source: torch.Tensor,
    depth: torch.Tensor,
    K: torch.Tensor,
    T_source_from_target: torch.Tensor,
    aspect: float = 1.0,
) -> torch.Tensor:
    """``f_x (B,)`` in pixels of the frames ``(B, 3, H, W)``; ``depth (B, 1, H, W)`` of the
    target; ``K (B, 3, 3)`` supplies the principal point; ``f_y = aspect * f_x`` (the ratio
    a resize to the networks' size gives square pixels). Searched over MIN_F..MAX_F times
    the width, coarse then fine, and refined by a parabola through the best three."""
    B, _, _, W = target.shape
    args = (target, source, depth, K, T_source_from_target, aspect)
    log_grid = torch.linspace(math.log(MIN_F * W), math.log(MAX_F * W), COARSE)
    step = float(log_grid[1] - log_grid[0])
    coarse = _errors(*args, log_grid.exp().expand(B, -1).to(target))
    centre = log_grid.to(target)[coarse.argmin(1)]
    offsets = torch.linspace(-step, step, FINE).to(target)
    log_fine = centre[:, None] + offsets
    fine = _errors(*args, log_fine.exp())
    best = fine.argmin(1).clamp(1, FINE - 2)
    rows = torch.arange(B)
    e0, e1, e2 = fine[rows, best - 1], fine[rows, best], fine[rows, best + 1]
    curvature = e0 - 2 * e1 + e2
    shift = torch.where(curvature > 0, 0.5 * (e0 - e2) / curvature.clamp_min(1e-12), 0.0)
    h = float(offsets[1] - offsets[0])
    return (log_fine[rows, best] + shift.clamp(-1, 1) * h).exp()
