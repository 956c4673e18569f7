"""A lane's lateral correction as a function of distance ahead, fitted to the corrections that
the image's ridges ask for (``ys`` ahead, ``ds`` sideways): a robust straight line to lock a
lane, a smooth piecewise-linear one to follow it, and the run of ridges that can be trusted.

Used by the second stage (``model.lane_refine``); pure numpy on arrays of metres.
"""

from __future__ import annotations

import numpy as np


def robust_line(
    ys: np.ndarray, ds: np.ndarray, min_support: int, spread_m: float
) -> tuple[float, float] | None:
    """``d = a + b y`` through the samples that agree: the median's inliers, refitted; None
    unless ``min_support`` of them lie within ``spread_m`` of the line."""
    keep = np.abs(ds - np.median(ds)) < 2.5 * spread_m
    for _ in range(2):
        if keep.sum() < min_support:
            return None
        if np.ptp(ys[keep]) > 5:
            b, a = np.polyfit(ys[keep], ds[keep], 1)
        else:
            b, a = 0.0, ds[keep].mean()
        keep = np.abs(ds - (a + b * ys)) < spread_m
    if keep.sum() < min_support:
        return None
    return float(a), float(b)


def knots_over(lo: float, hi: float, spacing_m: float) -> np.ndarray:
    """Knots every ``spacing_m`` from ``lo`` past ``hi`` (just the two ends if closer)."""
    hi = max(hi, lo + 1e-3)
    return np.arange(lo, hi + spacing_m, spacing_m) if hi - lo > spacing_m else np.array([lo, hi])


def smooth_fit(ys: np.ndarray, ds: np.ndarray, knots: np.ndarray, smooth: float) -> np.ndarray:
    """Corrections at ``knots``: linear between them through ``(ys, ds)`` in least squares,
    each knot's second difference weighted by ``smooth`` against one sample's residual."""
    n = len(knots)
    if n == 1:
        return np.array([np.median(ds)])
    k = np.clip(np.searchsorted(knots, ys) - 1, 0, n - 2)
    w = np.clip((ys - knots[k]) / (knots[k + 1] - knots[k]), 0.0, 1.0)
    A = np.zeros((len(ys) + n - 2, n))
    rows = np.arange(len(ys))
    A[rows, k], A[rows, k + 1] = 1 - w, w
    for j in range(n - 2):
        A[len(ys) + j, j : j + 3] = smooth * np.array([1.0, -2.0, 1.0])
    b = np.concatenate([ds, np.zeros(n - 2)])
    # The normal equations (tiny systems: a lstsq call costs several times more here).
    return np.linalg.solve(A.T @ A + 1e-9 * np.eye(n), A.T @ b)


def run_extent(ys: np.ndarray, lo: float, hi: float, max_gap_m: float) -> tuple[float, float]:
    """The interval ``[lo, hi]`` grown over the distances ``ys`` on either side while no gap
    between neighbours exceeds ``max_gap_m``."""
    ys = np.sort(ys)
    for v in ys[ys > hi]:
        if v - hi > max_gap_m:
            break
        hi = float(v)
    for v in ys[ys < lo][::-1]:
        if lo - v > max_gap_m:
            break
        lo = float(v)
    return lo, hi


def extended(y: np.ndarray, knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The correction at ``y``: linear between knots, carried on straight past the ends."""
    d = np.interp(y, knots, values)
    if len(knots) < 2:
        return d
    s0 = (values[1] - values[0]) / (knots[1] - knots[0])
    s1 = (values[-1] - values[-2]) / (knots[-1] - knots[-2])
    d = np.where(y < knots[0], values[0] + s0 * (y - knots[0]), d)
    return np.where(y > knots[-1], values[-1] + s1 * (y - knots[-1]), d)
