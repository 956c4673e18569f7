"""Fusion on synthetic traversals with known GPS offsets: the true lines come back to within
centimetres, in any order, continuous across segment boundaries; a lane one device saw stays
one device's."""

from __future__ import annotations

import numpy as np

from fusion.fuse import fuse
from geometry.polyline import arc_length, point_to_polyline_distance
from tests.fusion.world import LINES, biased_fleet, traversal, true_line


def _errors(lane_points: np.ndarray) -> tuple[int, np.ndarray]:
    """The true line nearest a fused lane, and each point's distance from it."""
    d = [point_to_polyline_distance(lane_points[:, :2], true_line(t)) for t, _ in LINES]
    k = int(np.argmin([np.median(x) for x in d]))
    return k, d[k]


def test_known_offsets_are_removed_and_the_true_lines_recovered():
    fleet, offsets = biased_fleet(8, bias_m=1.5)
    assert np.abs(offsets).max() > 2.0  # some traversals are off by most of a lane
    result = fuse(fleet)
    assert len(result.lanes) == len(LINES)
    found = set()
    for lane in result.lanes:
        k, err = _errors(lane.points)
        found.add(k)
        assert np.median(err) < 0.03 and np.percentile(err, 95) < 0.06, (k, err.max())
        assert lane.n_observations == 8 and lane.n_devices == 4 and lane.n_contributors == 3
        assert lane.category == LINES[k][1] and 0 < lane.sigma_m < 0.1
    assert found == set(range(len(LINES)))
    # The offsets removed are the biases, to a few centimetres across the road (along a
    # gently curving road the offset along it is held by the prior only).
    for i, bias in enumerate(offsets):
        err = result.offsets[f"seg-{i:02d}"] + bias
        assert np.linalg.norm(err) < 0.5


def test_a_plain_average_of_biased_traversals_is_worse():
    fleet, _ = biased_fleet(8, bias_m=1.5)
    no_search = fuse(fleet, _no_offsets())
    fused = fuse(fleet)
    worst_plain = max(np.median(_errors(ln.points)[1]) for ln in no_search.lanes)
    worst_fused = max(np.median(_errors(ln.points)[1]) for ln in fused.lanes)
    assert worst_plain > 10 * worst_fused


def _no_offsets():
    from fusion.types import FusionConfig

    return FusionConfig(offset_search_m=0.0, offset_prior_m=1e-6, rounds=0)


def test_the_order_of_the_traversals_does_not_matter():
    fleet, _ = biased_fleet(6, seed=3)
    a = fuse(fleet)
    b = fuse(list(reversed(fleet)))
    c = fuse(fleet[2:] + fleet[:2])
    for other in (b, c):
        assert len(other.lanes) == len(a.lanes)
        for la, lb in zip(a.lanes, other.lanes):
            assert np.abs(la.points - lb.points).max() < 0.01


def test_segments_that_meet_make_one_continuous_lane():
    rng = np.random.default_rng(5)
    early = [traversal(f"early-{i}", (0.0, 0.0), rng, s_range=(20.0, 170.0)) for i in range(2)]
    late = [traversal(f"late-{i}", (0.0, 0.0), rng, s_range=(160.0, 320.0)) for i in range(2)]
    result = fuse(early + late)
    assert len(result.lanes) == len(LINES)
    for lane in result.lanes:
        step = np.linalg.norm(np.diff(lane.points[:, :2], axis=0), axis=1)
        assert step.max() < 1.5  # no gap where the segments meet
        assert arc_length(lane.points[:, :2])[-1] > 300.0  # from the first to the last
        assert lane.n_observations == 4


def test_a_line_only_one_device_saw_stays_that_devices():
    rng = np.random.default_rng(2)
    extra = ((11.5, 20),)  # a line only cam-x drove close enough to see
    fleet = [traversal(f"a-{i}", (0.0, 0.0), rng, device=f"cam-{i}") for i in range(3)]
    fleet += [traversal(f"x-{i}", (0.0, 0.0), rng, device="cam-x", lines=LINES + extra)
              for i in range(3)]  # fmt: skip
    result = fuse(fleet)
    lone = [ln for ln in result.lanes if ln.n_devices == 1]
    assert len(lone) == 1 and lone[0].n_observations == 3
    assert np.median(point_to_polyline_distance(lone[0].points[:, :2], true_line(11.5))) < 0.05
