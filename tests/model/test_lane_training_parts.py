"""Targets, anchor assignment, losses and decoding of Depth3DLane's lane head."""

import numpy as np
import pytest
import torch

from model.lane_anchors import ANCHOR_Y, anchor_set
from model.lane_decode import CONF, TEST_CONF, decode_lanes, filled_visibility, nms
from model.lane_loss import ALPHA, LaneHeadOutput, focal_loss, lane_loss
from model.lane_offset_field import offset_field
from model.lane_targets import NEGATIVES, POSITIVES, assign, lane_targets

ANCHORS = anchor_set()
AX, AZ = (torch.tensor(a, dtype=torch.float32) for a in ANCHORS.points())


def lane(x0, slope=0.0, y=(8.0, 62.0)):
    ys = np.linspace(*y, 30)
    return np.stack([x0 + slope * ys, ys, 0.01 * ys], 1)


def test_targets_cover_the_lane_and_fold_the_right_road_edge():
    t = lane_targets([lane(1.8, y=(10.0, 50.0))], [21], ANCHOR_Y)
    assert t.label.tolist() == [20]
    assert t.vis[0].tolist() == [float(10 <= y <= 50) for y in ANCHOR_Y]
    assert t.x[0, 1] == pytest.approx(1.8) and t.z[0, 1] == pytest.approx(0.1)


def test_a_lane_on_an_anchor_takes_it_and_its_neighbours_as_positives():
    j = int(
        np.nonzero(np.isclose(ANCHORS.start_x, 0.0) & (ANCHORS.yaw == 0) & (ANCHORS.pitch == 0))[0][
            0
        ]
    )
    gt = np.stack([AX[j].numpy(), ANCHOR_Y, AZ[j].numpy()], 1)
    t = lane_targets([gt, lane(-7.0)], [2, 1], ANCHOR_Y)
    a = assign(AX, AZ, t, torch.Generator().manual_seed(0))
    assert len(a.positive) == 2 * POSITIVES and j in a.positive[a.positive_lane == 0].tolist()
    assert len(a.negative) == 2 * NEGATIVES
    assert not set(a.negative.tolist()) & set(a.positive.tolist())


def test_focal_loss_is_the_formula():
    logits = torch.tensor([[2.0, 0.5, -1.0], [0.0, 0.0, 3.0]])
    target = torch.tensor([0, 2])
    p = torch.softmax(logits, -1)[torch.arange(2), target]
    expected = (-ALPHA * (1 - p) ** 2 * torch.log(p)).sum()
    assert focal_loss(logits, target) == pytest.approx(float(expected))


def test_a_perfect_regression_costs_nothing_but_classification():
    t = lane_targets([lane(1.9, 0.02), lane(-1.7)], [1, 2], ANCHOR_Y)
    M, N = AX.shape
    dx, dz = torch.zeros(1, M, N), torch.zeros(1, M, N)
    a = assign(AX, AZ, t, torch.Generator().manual_seed(0))
    dx[0, a.positive] = t.x[a.positive_lane] - AX[a.positive]
    dz[0, a.positive] = t.z[a.positive_lane] - AZ[a.positive]
    vis = torch.full((1, M, N), -30.0)
    vis[0, a.positive] = 60.0 * t.vis[a.positive_lane] - 30.0
    out = LaneHeadOutput(torch.zeros(1, M, 21), dx, dz, vis)
    loss = lane_loss(out, AX, AZ, [t], torch.Generator().manual_seed(0))
    assert loss.x == pytest.approx(0.0, abs=1e-6) and loss.z == pytest.approx(0.0, abs=1e-6)
    assert loss.visibility == pytest.approx(0.0, abs=1e-6) and loss.classification > 0
    off = lane_loss(
        LaneHeadOutput(torch.zeros(1, M, 21), dx + 0.5, dz, vis),
        AX,
        AZ,
        [t],
        torch.Generator().manual_seed(0),
    )
    assert off.x == pytest.approx(0.5, rel=1e-4)  # every visible sample 0.5 m off


def test_decoding_keeps_the_best_of_near_duplicates():
    N = len(ANCHOR_Y)
    x = torch.tensor([[1.8] * N, [1.9] * N, [-1.8] * N, [5.0] * N])
    z = torch.zeros(4, N)
    vis = torch.full((4, N), 5.0)
    logits = torch.tensor([[-3.0, 3.0, 0], [-2.0, 2.0, 0], [-3.0, 0, 3.0], [3.0, 0, 0]])
    lanes = decode_lanes(logits, x, z, vis, ANCHOR_Y)
    assert [ln.category for ln in lanes] == [1, 2]  # the duplicate and the background are gone
    assert lanes[0].points[:, 0] == pytest.approx(1.8)


def test_visibility_gaps_are_filled_between_the_first_and_last_visible_sample():
    v = torch.tensor([[0.1, 0.9, 0.2, 0.8, 0.1]])
    assert filled_visibility(v).tolist() == [[False, True, True, True, False]]


def test_nms_is_greedy_a_suppressed_proposal_suppresses_nothing():
    N = len(ANCHOR_Y)
    x = torch.tensor([[0.0] * N, [1.5] * N, [3.0] * N])  # 1.5 m apart: each near the next
    vis = torch.ones(3, N, dtype=torch.bool)
    kept = nms(x, torch.zeros(3, N), vis, torch.tensor([0.9, 0.8, 0.7]))
    assert kept == [0, 2]
    disjoint = vis.clone()
    disjoint[0, N // 2 :] = False
    disjoint[1, : N // 2] = False  # no sample both see: no distance, no suppression
    assert nms(x, torch.zeros(3, N), disjoint, torch.tensor([0.9, 0.8, 0.7])) == [0, 1]


def test_the_offset_field_points_each_cell_to_the_nearest_lane_in_its_row():
    slanted = np.array([[10.3, 2.0], [14.3, 6.0]])  # (column, row): one cell right per row
    beside = np.array([[20.0, 0.0], [20.0, 8.0]])
    field, valid = offset_field([slanted, beside], h=8, w=32)
    row = 3  # centre 3.5: the slanted lane crosses at column 11.8
    assert field[row, 11] == pytest.approx(11.8 - 11.5)
    assert field[row, 9] == pytest.approx(11.8 - 9.5)
    assert valid[row].tolist() == [
        abs(c + 0.5 - 11.8) <= 4 or abs(c + 0.5 - 20) <= 4 for c in range(32)
    ]
    assert field[row, 17] == pytest.approx(20.0 - 17.5)  # nearer the other lane
    assert not valid[0, :16].any()  # above the slanted lane's first row: only the other


def test_proposals_between_the_nms_and_the_test_thresholds_are_not_reported():
    N = len(ANCHOR_Y)
    x = torch.tensor([[1.8] * N, [-1.8] * N])
    logits = torch.full((2, 21), -30.0)
    logits[:, 0] = 0.0
    logits[0, 1] = float(np.log(0.4 / 0.6))  # score 0.4: past CONF, short of TEST_CONF
    logits[1, 1] = float(np.log(0.9 / 0.1))  # score 0.9
    lanes = decode_lanes(logits, x, torch.zeros(2, N), torch.full((2, N), 5.0), ANCHOR_Y)
    assert [round(ln.score, 3) for ln in lanes] == [0.9]
    assert CONF < 0.4 < TEST_CONF
