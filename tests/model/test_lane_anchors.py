"""Anchor counts for the paper's and Anchor3DLane's sets, and their geometry."""

import numpy as np
import pytest

from model.lane_anchors import ANCHOR_Y, anchor_set

ANCHOR3DLANE_PITCHES = (5, 2, 1, 0, -1, -2, -5)
ANCHOR3DLANE_YAWS = (30, 20, 15, 10, 7, 5, 3, 1, 0, -1, -3, -5, -7, -10, -15, -20, -30)


def test_anchor_counts_after_the_cut():
    # 45 x 5 x 15 = 3375 raw; the counts after the cut as recomputed from Anchor3DLane's rule
    # (../shared/reference/model-anchors.md, section 2.2), and ours with the paper's 20 m.
    assert len(anchor_set(30.0)) == 2935
    assert len(anchor_set(30.0, 45, ANCHOR3DLANE_PITCHES, ANCHOR3DLANE_YAWS)) == 4431
    paper = anchor_set()
    assert len(paper) == 2745
    assert np.abs(paper.start_x).max() == pytest.approx(20.0)


def test_anchors_are_straight_lines_at_their_pitch_and_yaw():
    a = anchor_set()
    x, z = a.points()
    assert x.shape == z.shape == (len(a), len(ANCHOR_Y))
    i = np.nonzero(
        np.isclose(a.start_x, 0.0)
        & np.isclose(a.pitch, np.radians(2))
        & np.isclose(a.yaw, np.radians(-10))
    )[0][0]
    assert x[i, -1] == pytest.approx(100.0 * np.tan(np.radians(-10)))
    assert z[i, 3] == pytest.approx(20.0 * np.tan(np.radians(2)))
    # Every kept anchor stays within the lateral extent for at least half of y = 1..100 m.
    dense_x, _ = a.points(np.linspace(1, 100, 100))
    assert ((np.abs(dense_x) < 20.0).mean(axis=1) >= 0.5).all()
    # A far-out start with a large outward yaw is cut.
    assert not (np.isclose(a.start_x, 20.0) & np.isclose(a.yaw, np.radians(20))).any()
