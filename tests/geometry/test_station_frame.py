"""Station coordinates along a line: arc length and signed side, back and forth, and past the
line's ends."""

from __future__ import annotations

import numpy as np

from geometry.station_frame import StationFrame


def test_projection_gives_arc_length_and_signed_side():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])  # east, then north
    pts = np.array([[3.0, 2.0], [3.0, -1.5], [12.0, 4.0], [9.0, 6.0]])
    s, d = StationFrame(line).project(pts)
    assert np.allclose(s, [3.0, 3.0, 14.0, 16.0]) and np.allclose(d, [2.0, -1.5, -2.0, 1.0])


def test_points_and_stations_round_trip_and_the_ends_continue():
    t = np.linspace(0.0, np.pi / 2, 60)
    arc = np.stack([30.0 * np.cos(t), 30.0 * np.sin(t)], 1)  # a quarter circle between straights
    frame = StationFrame(np.concatenate([[[30.0, -10.0]], arc, [[-10.0, 30.0]]]))
    s = np.array([12.0, 20.0, 35.0, 50.0])
    d = np.array([1.5, -2.0, 0.5, -0.5])
    # Exactly on the line; off it to within what the reference's 0.5 m chords allow near their
    # corners (a point offset from one chord may lie nearer its neighbour).
    s1, d1 = frame.project(frame.point(s))
    assert np.allclose(s1, s, atol=1e-9) and np.allclose(d1, 0.0, atol=1e-9)
    s2, d2 = frame.project(frame.point(s, d))
    assert np.allclose(s2, s, atol=0.03) and np.allclose(d2, d, atol=0.03)
    # Before the start (heading north) and past the end (heading west) the line goes on
    # straight: 5 m before it, and 4 m past it and 1 m to its right (north).
    s3, d3 = frame.project(np.array([[30.0, -15.0], [-14.0, 31.0]]))
    assert np.allclose(s3, [-5.0, frame.length + 4.0], atol=1e-6)
    assert np.allclose(d3, [0.0, -1.0], atol=1e-6)
    assert frame.near(np.array([[30.0, -9.0]]), 0.5) and not frame.near(np.array([[0.0, 0.0]]), 5.0)
