import numpy as np
import pytest

from geometry.polyline import (
    arc_length,
    chamfer_distance,
    hausdorff_distance,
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
