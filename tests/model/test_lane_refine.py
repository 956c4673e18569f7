"""The second stage: a proposal beside a painted line moves onto it, follows it where it curves
away from a straight proposal, and reaches down to the paint near the car and on past the
proposal's end; a painted proposal on bare road is dropped, two on the same paint become one,
and a kerb stays where it is."""

import numpy as np

from model.lane_decode import DetectedLane
from model.lane_refine import FLAT_M, refine_lanes

W, H = 960, 540
K = np.array([[600.0, 0, W / 2], [0, 600.0, H / 2], [0, 0, 1]])
T = np.eye(4)
T[:3, :3] = [[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]  # level: ego x right, y ahead, z up
T[:3, 3] = T[:3, :3] @ np.array([0.0, 0.0, -1.5])  # 1.5 m above the ego origin
LINE_X = 1.8


def line_x(y: np.ndarray, bend: float) -> np.ndarray:
    """Where the painted line is ``y`` ahead: ``LINE_X``, curving away by ``bend * y**2``."""
    return LINE_X + bend * y**2


def road_with_a_line(rng, bend: float = 0.0) -> np.ndarray:
    """A grey road seen by the camera with one 15 cm white line along ``line_x``, and noise."""
    u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    down = rays[..., 1]
    with np.errstate(divide="ignore"):
        s = np.where(down > 1e-3, 1.5 / down, np.inf)  # distance ahead to the ground
    x = rays[..., 0] * s
    grey = np.where(np.isfinite(s), 70.0, 160.0)
    with np.errstate(invalid="ignore"):
        paint = np.isfinite(s) & (np.abs(x - line_x(s, bend)) < 0.075)
    grey = np.where(paint, 200.0, grey) + rng.normal(0, 3, grey.shape)
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, -1)


def lane(x0: float, category: int = 2, first: float = 5.0, z: float = 0.0) -> DetectedLane:
    y = np.arange(first, 60.0, 5.0)
    return DetectedLane(np.stack([x0 + 0 * y, y, z + 0 * y], 1), category, 0.9)


def test_a_proposal_beside_the_paint_moves_onto_it():
    image = road_with_a_line(np.random.default_rng(0))
    (moved,) = refine_lanes(image, K, T, [lane(LINE_X + 0.35)])
    near = moved.points[moved.points[:, 1] <= 40]
    assert np.abs(near[:, 0] - LINE_X).max() < 0.05
    assert set(lane(0).points[:, 1]) <= set(moved.points[:, 1])  # every proposed point stays
    assert moved.points[-1, 1] > 70  # followed on past the proposal's end (55 m)
    assert np.abs(moved.points[:, 0] - LINE_X).max() < 0.1


def test_a_straight_proposal_follows_the_line_where_it_curves_away():
    bend = 1.0 / 2500  # 1 m off the straight line 50 m ahead
    image = road_with_a_line(np.random.default_rng(2), bend)
    proposal = lane(LINE_X + 0.2)
    (moved,) = refine_lanes(image, K, T, [proposal])
    far = moved.points[(moved.points[:, 1] >= 40) & (moved.points[:, 1] <= 55)]
    truth = line_x(far[:, 1], bend)
    assert np.abs(proposal.points[-3:, 0] - line_x(proposal.points[-3:, 1], bend)).min() > 0.4
    assert np.abs(far[:, 0] - truth).max() < 0.15


def test_a_lane_that_starts_late_reaches_down_to_the_paint_with_ground_heights_near():
    image = road_with_a_line(np.random.default_rng(3))
    proposal = lane(LINE_X + 0.3, first=15.0, z=0.05)
    (moved,) = refine_lanes(image, K, T, [proposal])
    pts = moved.points
    assert pts[0, 1] < 6.0
    assert np.all(np.diff(pts[:, 1]) > 0)
    near = pts[pts[:, 1] <= 20]
    assert np.abs(near[:, 0] - LINE_X).max() < 0.05
    assert np.all(pts[pts[:, 1] <= FLAT_M[0], 2] == 0.0)  # on the ground the wheels stand on
    assert pts[-1, 2] == 0.05  # the network's own height far ahead


def test_a_painted_proposal_on_bare_road_is_dropped_and_a_kerb_stays_put():
    image = road_with_a_line(np.random.default_rng(1))
    kerb = lane(LINE_X + 0.35, category=20)
    (kept,) = refine_lanes(image, K, T, [lane(-3.0), kerb])
    assert kept is kerb


def test_two_proposals_on_the_same_paint_become_one():
    image = road_with_a_line(np.random.default_rng(4))
    near, nearer = lane(LINE_X + 0.35), lane(LINE_X - 0.2)
    out = refine_lanes(image, K, T, [near, nearer])
    assert len(out) == 1
    assert np.abs(out[0].points[out[0].points[:, 1] <= 40, 0] - LINE_X).max() < 0.05
