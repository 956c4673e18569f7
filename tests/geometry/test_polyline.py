import numpy as np
import pytest

from geometry.polyline import (
    arc_length,
    chamfer_distance,
    hausdorff_distance,
    pieces_outside_circles,
    point_to_polyline_distance,
    resample_at_y,
    resample_by_arc_length,
)


def test_resample_at_y_golden_with_extrapolation_and_visibility():
    lane = np.array([[2.0, 10.0, 0.0], [0.0, 0.0, 0.0], [4.0, 20.0, 1.0]])  # unsorted on purpose
    r = resample_at_y(lane, np.array([-5.0, 5.0, 15.0, 25.0, 30.0]), margin=5.0)
    np.testing.assert_allclose(r.x, [-1.0, 1.0, 3.0, 5.0, 6.0])
    np.testing.assert_allclose(r.z, [0.0, 0.0, 0.5, 1.5, 2.0])
    assert r.visible.tolist() == [True, True, True, True, False]


def test_resample_at_y_needs_two_distinct_points():
    with pytest.raises(ValueError):
        resample_at_y(np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]), np.arange(3.0))


def test_arc_length_and_resampling():
    line = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])
    np.testing.assert_allclose(arc_length(line), [0.0, 5.0, 11.0])
    pts = resample_by_arc_length(line, 2.0)
    assert len(pts) == 7
    np.testing.assert_allclose(pts[-1], [3.0, 10.0])
    steps = np.linalg.norm(np.diff(pts[:-1], axis=0), axis=1)
    assert steps.max() <= 2.0 + 1e-9
    # Every sample lies on the original line (corners are cut only between samples).
    assert point_to_polyline_distance(pts, line).max() < 1e-9


def test_distances_golden():
    a = np.array([[0.0, 0.0], [10.0, 0.0]])
    b = np.array([[0.0, 1.0], [10.0, 1.0]])
    np.testing.assert_allclose(
        point_to_polyline_distance(np.array([[5.0, 3.0], [-3.0, 4.0]]), a), [3.0, 5.0]
    )
    assert chamfer_distance(a, b) == pytest.approx(1.0)
    c = np.array([[0.0, 0.0], [10.0, 2.0]])
    assert hausdorff_distance(a, c) == pytest.approx(2.0)


def test_boxes_near_a_box():
    from geometry.polyline import bounding_box, boxes_near

    box = bounding_box(np.array([[0.0, 0.0], [10.0, 2.0]]))
    assert box.tolist() == [0.0, 0.0, 10.0, 2.0]
    boxes = np.array([[11.0, 0.0, 12.0, 1.0], [20.0, 0.0, 21.0, 1.0], [-2.0, -1.0, -1.0, 0.0]])
    assert boxes_near(box, boxes, 1.5).tolist() == [0, 2]
    assert boxes_near(box, boxes, 0.5).tolist() == []


def test_pieces_outside_circles_cut_at_the_edge_and_keep_every_coordinate():
    line = np.stack([np.linspace(-50, 50, 11), np.zeros(11), np.linspace(0, 10, 11)], axis=1)
    pieces = pieces_outside_circles(line, np.array([[0.0, 0.0]]), np.array([12.0]))
    assert len(pieces) == 2
    left, right = pieces
    assert left[0] == pytest.approx(line[0]) and right[-1] == pytest.approx(line[-1])
    assert left[-1] == pytest.approx([-12.0, 0.0, 3.8])  # height interpolated at the cut
    assert right[0] == pytest.approx([12.0, 0.0, 6.2])
    for p in pieces:
        assert np.all(np.hypot(p[:, 0], p[:, 1]) >= 12.0 - 1e-9)
    # Wholly inside: nothing; no circle: the line itself; a circle it passes by: untouched.
    assert pieces_outside_circles(line, np.array([[0.0, 0.0]]), np.array([100.0])) == []
    assert pieces_outside_circles(line, np.empty((0, 2)), np.empty(0))[0] is line
    (whole,) = pieces_outside_circles(line, np.array([[0.0, 30.0]]), np.array([5.0]))
    assert whole == pytest.approx(line)
