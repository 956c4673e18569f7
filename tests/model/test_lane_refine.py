"""The second stage: a proposal beside a painted line moves onto it; one on bare road, and a
kerb, stay where they are."""

import numpy as np
import pytest

from model.lane_decode import DetectedLane
from model.lane_refine import refine_lanes

W, H = 960, 540
K = np.array([[600.0, 0, W / 2], [0, 600.0, H / 2], [0, 0, 1]])
T = np.eye(4)
T[:3, :3] = [[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]  # level: ego x right, y ahead, z up
T[:3, 3] = T[:3, :3] @ np.array([0.0, 0.0, -1.5])  # 1.5 m above the ego origin
LINE_X = 1.8


def road_with_a_line(rng) -> np.ndarray:
    """A grey road seen by the camera with one 15 cm white line at x = LINE_X, and noise."""
    u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    down = rays[..., 1]
    with np.errstate(divide="ignore"):
        s = np.where(down > 1e-3, 1.5 / down, np.inf)  # distance to the ground along z
    x = rays[..., 0] * s
    grey = np.where(np.isfinite(s), 70.0, 160.0)
    paint = np.isfinite(s) & (np.abs(x - LINE_X) < 0.075)
    grey = np.where(paint, 200.0, grey) + rng.normal(0, 3, grey.shape)
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, -1)


def lane(x0: float, category: int = 2) -> DetectedLane:
    y = np.arange(5.0, 60.0, 5.0)
    return DetectedLane(np.stack([x0 + 0 * y, y, 0 * y], 1), category, 0.9)


def test_a_proposal_beside_the_paint_moves_onto_it():
    image = road_with_a_line(np.random.default_rng(0))
    (moved,) = refine_lanes(image, K, T, [lane(LINE_X + 0.35)])
    near = moved.points[moved.points[:, 1] <= 40]
    assert np.abs(near[:, 0] - LINE_X).max() < 0.05
    assert moved.points[:, 1] == pytest.approx(lane(0).points[:, 1])


def test_a_proposal_on_bare_road_and_a_kerb_stay_put():
    image = road_with_a_line(np.random.default_rng(1))
    bare, kerb = refine_lanes(image, K, T, [lane(-3.0), lane(LINE_X + 0.35, category=20)])
    assert np.array_equal(bare.points, lane(-3.0).points)
    assert np.array_equal(kerb.points, lane(LINE_X + 0.35).points)
