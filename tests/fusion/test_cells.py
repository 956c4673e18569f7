"""The map's fixed cells: which cells a drive comes near, lines cut to a cell, and the cut at
a shared edge that two neighbouring cells make at the same point."""

from __future__ import annotations

from dataclasses import replace
from datetime import timedelta

import numpy as np

from fusion.cells import MARGIN_DEG, Cell, cells_near, cut_lines, latest
from fusion.types import TraversalLine
from geometry.polyline import arc_length, pieces_inside_box
from tests.fusion.world import START, traversal


def test_a_line_across_two_cells_is_cut_once_at_their_shared_edge():
    a, b = Cell(1000, 10400), Cell(1001, 10400)
    t = np.linspace(0.0, 1.0, 57)
    # From inside a, across the edge at lon 5.005, into b, with a height that changes.
    line = np.column_stack([5.003 + 0.004 * t, 52.001 + 0.002 * t**2, 40.0 + t])
    left, right = pieces_inside_box(line, a.box()), pieces_inside_box(line, b.box())
    assert len(left) == len(right) == 1
    np.testing.assert_allclose(left[0][-1], right[0][0])
    assert left[0][-1][0] == a.box()[2] == b.box()[0]  # on the edge itself
    whole = arc_length(line[:, :2])[-1]
    parts = arc_length(left[0][:, :2])[-1] + arc_length(right[0][:, :2])[-1]
    assert abs(parts - whole) < 1e-9
    # A box the line never enters cuts nothing; one it stays inside keeps it whole.
    assert pieces_inside_box(line, Cell(1000, 10401).box()) == []
    (whole_piece,) = pieces_inside_box(line, (4.0, 51.0, 6.0, 53.0))
    np.testing.assert_array_equal(whole_piece, line)


def test_a_line_that_leaves_and_comes_back_is_two_pieces():
    x = np.linspace(0.0, 10.0, 101)
    line = np.column_stack([x, np.sin(x)])
    pieces = pieces_inside_box(line, (0.0, -0.5, 10.0, 2.0))
    assert len(pieces) == 2  # it dips below -0.5 once, between x = pi + 0.52 and 2 pi - 0.52
    assert all(p[:, 1].min() >= -0.5 - 1e-12 for p in pieces)
    np.testing.assert_allclose([pieces[0][-1, 1], pieces[1][0, 1]], [-0.5, -0.5])


def test_the_cells_a_drive_comes_near():
    c = Cell(1000, 10400)
    lon0, lat0, lon1, lat1 = c.box()
    middle = cells_near([(lon0 + lon1) / 2], [(lat0 + lat1) / 2])
    assert middle == [c]
    # Just inside the south-west corner: within the margin of three neighbours too.
    corner = cells_near([lon0 + MARGIN_DEG / 2], [lat0 + MARGIN_DEG / 2])
    assert corner == sorted([c, Cell(999, 10400), Cell(1000, 10399), Cell(999, 10399)])
    assert Cell.parse(c.key) == c and cells_near([], []) == []
    # The cell's frame is at its centre; its widened box holds the margin on every side.
    box = c.enu_box()
    assert np.all(np.abs(box[:2] + box[2:]) < 1.0)
    assert box[2] - box[0] > 0.0069 * 111_320 * np.cos(np.radians(52.0))


def test_lines_cut_to_a_box_keep_their_support_and_a_share_of_their_detections():
    pts = np.column_stack([np.arange(0.0, 100.0), np.zeros(100), np.ones(100)])
    line = TraversalLine("s", pts, np.linspace(0.0, 9.9, 100), 2, 0.8, 40)
    (cut,) = cut_lines([line], np.array([-10.0, -5.0, 49.5, 5.0]))
    assert cut.points[-1, 0] == 49.5 and len(cut.points) == 51
    np.testing.assert_allclose(cut.support[-1], 4.95)
    assert cut.n_detections == 21 and cut.category == 2
    # A sliver of less than MIN_POINTS stations is no line.
    assert cut_lines([line], np.array([98.5, -5.0, 120.0, 5.0])) == []


def test_a_cell_is_fused_from_its_most_recent_traversals():
    rng = np.random.default_rng(0)
    travs = [traversal(f"s{k}", (0.0, 0.0), rng, s_range=(20.0, 40.0)) for k in range(5)]
    travs = [replace(t, seen_at=START + timedelta(days=d)) for t, d in zip(travs, (3, 1, 4, 0, 2))]
    assert [t.segment_id for t in latest(travs, 3)] == ["s0", "s2", "s4"]
    assert len(latest(travs, 10)) == 5
