"""Lanes followed through a traversal's frames: a straight street along x with lines at known
offsets, a car driving it (changing lanes in the middle where told), and detections that are
each shifted sideways as a whole by their own error, as the network's are."""

from __future__ import annotations

import numpy as np
import pytest

from fusion.lane_tracking import track_lanes
from fusion.types import FrameLane

LINES = ((-3.5, 2), (0.0, 1), (3.5, 1), (5.6, 20))  # offset (m), category
SPACING_M = 5.0  # the car's travel between detected frames


def car_y(x: np.ndarray, lane_change: bool) -> np.ndarray:
    """The car's lateral position: the lane at -1.75, to +1.75 over 40 m from x = 150."""
    if not lane_change:
        return np.full_like(x, -1.75)
    w = np.clip((x - 150.0) / 40.0, 0.0, 1.0)
    return -1.75 + 3.5 * (0.5 - 0.5 * np.cos(np.pi * w))


def drive(rng, shift_m: float, *, lane_change=False, lines=LINES, x_end=300.0):
    """The path, the detections, and each detection's true offset."""
    x = np.arange(0.0, x_end, 0.5)
    path = np.column_stack([x, car_y(x, lane_change), np.zeros(len(x))])
    lanes, truth = [], []
    for k, x_car in enumerate(np.arange(0.0, x_end - 45.0, SPACING_M)):
        ahead = np.arange(x_car + 4.0, x_car + 40.0, 2.0)
        for offset, cat in lines:
            err = rng.normal(0.0, shift_m)
            y = offset + err + rng.normal(0.0, 0.03, len(ahead))
            z = rng.normal(0.0, 0.05, len(ahead))
            lanes.append(FrameLane(np.column_stack([ahead, y, z]), cat, 0.8, 10 * k))
            truth.append(offset)
    return path, lanes, np.array(truth)


def offset_errors(lanes, truth) -> np.ndarray:
    """Each detection's median offset from its true line over its nearest 30 m."""
    return np.array([np.median(ln.points[ln.points[:, 0] <= ln.points[0, 0] + 30.0, 1]) - t
                     for ln, t in zip(lanes, truth)])  # fmt: skip


@pytest.mark.parametrize("lane_change", [False, True])
def test_tracking_takes_most_of_the_scatter_out_and_adds_no_bias(lane_change):
    rng = np.random.default_rng(3)
    path, lanes, truth = drive(rng, 0.6, lane_change=lane_change)
    raw = offset_errors(lanes, truth)
    tracked = track_lanes(lanes, path)
    got = offset_errors([t.lane for t in tracked], truth[[t.source for t in tracked]])
    assert len(tracked) >= 0.9 * len(lanes)
    assert np.std(got) < 0.6 * np.std(raw), (np.std(got), np.std(raw))
    assert abs(np.mean(got)) < abs(np.mean(raw)) + 0.1
    # Heights are smoothed too.
    raw_z = np.std(np.concatenate([ln.points[:, 2] for ln in lanes]))
    assert np.std(np.concatenate([t.lane.points[:, 2] for t in tracked])) < 0.5 * raw_z


def test_a_kerb_and_the_line_two_metres_inside_it_stay_apart():
    rng = np.random.default_rng(4)
    path, lanes, truth = drive(rng, 0.15)
    tracked = track_lanes(lanes, path)
    assert len({t.track for t in tracked}) == len(LINES)
    for t in tracked:
        assert t.lane.category == lanes[t.source].category
        assert t.lane.frame_index == lanes[t.source].frame_index
    got = offset_errors([t.lane for t in tracked], truth[[t.source for t in tracked]])
    assert np.abs(got).max() < 0.3


def test_flickers_are_dropped():
    rng = np.random.default_rng(5)
    path, lanes, _ = drive(rng, 0.1, lines=LINES[:2])
    ghost = np.column_stack([np.arange(60.0, 90.0, 2.0), np.full(15, 12.0), np.zeros(15)])
    twice = [FrameLane(ghost + [5.0 * k, -22.0, 0.0], 1, 0.9, 10 * (12 + k)) for k in range(2)]
    lanes = [*lanes, FrameLane(ghost, 1, 0.9, 120), *twice]
    tracked = track_lanes(lanes, path)
    sources = {t.source for t in tracked}
    assert sources == set(range(len(lanes) - 3))
    assert track_lanes([], path) == []


def test_a_line_followed_for_twenty_kilometres_is_smoothed_in_bounded_pieces():
    # A long drive: one track of thousands of detections (the smoother fits its
    # stations a few hundred at a time, so memory does not grow with the track's length).
    rng = np.random.default_rng(6)
    x = np.arange(0.0, 20_000.0, 1.0)
    path = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    starts = np.arange(0.0, 19_900.0, SPACING_M)
    lanes = [FrameLane(np.column_stack([np.arange(c + 4.0, c + 30.0, 3.0),
                                        np.full(9, 1.8 + rng.normal(0.0, 0.3)), np.zeros(9)]),
                       1, 0.8, k) for k, c in enumerate(starts)]  # fmt: skip
    tracked = track_lanes(lanes, path)
    assert len(tracked) >= 0.99 * len(lanes)
    got = np.array([np.median(t.lane.points[:, 1]) for t in tracked])
    raw = np.array([np.median(ln.points[:, 1]) for ln in lanes])
    assert np.std(got - 1.8) < 0.6 * np.std(raw - 1.8)
