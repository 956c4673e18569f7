"""Registration along the road (``fusion.registration``): receivers whose biases wander along
a drive are followed knot by knot, so that the traversals agree with each other where one
rigid shift per traversal leaves them spread across the road."""

from __future__ import annotations

import numpy as np

from fusion.fuse import fuse
from fusion.types import FusionConfig
from tests.fusion.test_fuse import _errors
from tests.fusion.world import LINES, traversal

WANDER_M = 0.6  # across the road, over a period of 200 m


def _wander(phase: float):
    def bias(s: np.ndarray) -> np.ndarray:
        heading = 0.3 + 0.6 * np.sin(s / 120.0)  # the street's (tests/fusion/world.py)
        normal = np.stack([-np.sin(heading), np.cos(heading)], 1)
        return WANDER_M * np.sin(2 * np.pi * s / 200.0 + phase)[:, None] * normal

    return bias


def _fleet(wandering: bool):
    """Six traversals with small constant biases and, if ``wandering``, biases that wander
    across the road by +-0.6 m in three pairs of opposite phases (so that the fleet's mean,
    where the map belongs, stays on the true lines)."""
    rng = np.random.default_rng(5)
    biases = rng.normal(0.0, 0.3, (6, 2))
    biases -= biases.mean(0)
    phases = np.array([0.0, 1.0, 2 / 3, 5 / 3, 4 / 3, 7 / 3]) * np.pi
    return [
        traversal(f"seg-{i:02d}", tuple(biases[i]), rng, device=f"cam-{i}", contributor=i,
                  wander=_wander(phases[i]) if wandering else None)
        for i in range(6)
    ]  # fmt: skip


def _worst_median_error(result) -> float:
    return max(float(np.median(_errors(ln.points)[1])) for ln in result.lanes)


def test_wandering_receivers_are_followed_along_the_road():
    fleet = _fleet(wandering=True)
    rigid = fuse(fleet, FusionConfig(knot_m=0.0))
    along = fuse(fleet, FusionConfig())
    assert len(along.lanes) == len(LINES)
    # The baseline, computed here: with one shift per traversal the traversals stay spread
    # across the road by their wander (the map's sigma says so); registered along the road
    # they agree to centimetres, and the lines lie nearer the truth.
    spread_rigid = max(ln.sigma_m for ln in rigid.lanes)
    spread_along = max(ln.sigma_m for ln in along.lanes)
    assert spread_rigid > 0.25 and spread_along < 0.2 * spread_rigid
    assert _worst_median_error(along) < 0.7 * _worst_median_error(rigid)


def test_without_wander_the_knots_change_nothing_that_matters():
    fleet = _fleet(wandering=False)
    rigid = fuse(fleet, FusionConfig(knot_m=0.0))
    along = fuse(fleet, FusionConfig())
    assert len(along.lanes) == len(rigid.lanes) == len(LINES)
    assert _worst_median_error(along) < max(1.5 * _worst_median_error(rigid), 0.04)
