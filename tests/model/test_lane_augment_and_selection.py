"""Training-time augmentation (the mirror keeps image, camera and lanes consistent) and the
cheaper training step (heads over the selected anchors give the full step's loss)."""

import numpy as np
import pytest
import torch

from geometry.camera import project_with, projection_image_from_ego
from model.depth3dlane import Depth3DLane, lane_net_config
from model.lane_augment import Augmentation, mirror_sample, photometric
from model.lane_loss import lane_loss
from model.lane_targets import assign, training_selection
from tests.model.test_depth3dlane import batch


def _camera():
    W, H = 256, 160
    K = np.array([[200.0, 0, 121.0], [0, 200.0, 83.0], [0, 0, 1]])
    pitch, roll = np.radians(3.0), np.radians(1.0)
    base = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # level: x right, y down, z ahead
    rx = np.array(
        [[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]]
    )
    rz = np.array([[np.cos(roll), -np.sin(roll), 0], [np.sin(roll), np.cos(roll), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = rz @ rx @ base
    T[:3, 3] = [0.2, 1.5, -0.4]
    return W, H, K, T


def test_mirrored_lanes_project_onto_the_mirrored_image():
    W, H, K, T = _camera()
    ys = np.linspace(6.0, 60.0, 12)
    lane = np.stack([1.9 + 0.02 * ys, ys, 0.01 * ys], 1)
    image = torch.zeros(3, H, W)
    uv = project_with(projection_image_from_ego(K, T), lane)[0]
    for u, v in uv.astype(int):
        image[:, v, u] = 1.0
    img2, depth2, K2, T2, lanes2, cats2 = mirror_sample(
        image, torch.arange(W, dtype=torch.float32).expand(1, H, W), K, T, [lane], [5, 20]
    )
    assert depth2[0, 3, 0] == W - 1 and depth2[0, 3, W - 1] == 0
    uv2 = project_with(projection_image_from_ego(K2, T2), lanes2[0])[0]
    assert uv2[:, 0] == pytest.approx(W - uv[:, 0], abs=1e-6)
    assert uv2[:, 1] == pytest.approx(uv[:, 1], abs=1e-6)
    assert lanes2[0][:, 0] == pytest.approx(-lane[:, 0])
    assert cats2 == [6, 21]
    # The painted pixels moved where the mirrored camera sees the mirrored lane.
    for u, v in uv2:
        assert img2[0, int(v), int(np.floor(u))] == 1.0
    assert np.allclose(T2[:3, :3] @ T2[:3, :3].T, np.eye(3)) and np.linalg.det(T2[:3, :3]) > 0


def test_photometric_jitter_changes_pixels_within_range_and_follows_its_seed():
    image = torch.rand(3, 20, 30)
    a = photometric(image, Augmentation(), torch.Generator().manual_seed(1))
    b = photometric(image, Augmentation(), torch.Generator().manual_seed(1))
    c = photometric(image, Augmentation(), torch.Generator().manual_seed(2))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.min() >= 0 and a.max() <= 1 and (a - image).abs().mean() > 1e-3


def test_the_selected_anchor_step_gives_the_full_steps_loss_and_gradient():
    net = Depth3DLane(lane_net_config("tiny")).train()
    inputs, targets = batch(net.config)
    g = torch.Generator().manual_seed(0)
    assignments = [assign(net.anchor_x, net.anchor_z, t, g) for t in targets]
    select, local = training_selection(assignments)
    assert select.shape[1] < len(net.anchor_x) / 4  # the point: far fewer anchors
    full = net(*inputs)
    ref = lane_loss(full, net.anchor_x, net.anchor_z, targets, torch.Generator().manual_seed(0))
    ref.total.backward()
    g_ref = net.x_head[0].weight.grad.clone()
    net.zero_grad()
    part = net(*inputs, select=select)
    sel = lane_loss(part, net.anchor_x[select], net.anchor_z[select], targets, None, 1.0, local)
    sel.total.backward()
    assert float(sel.total.detach()) == pytest.approx(float(ref.total.detach()), rel=1e-5)
    assert torch.allclose(net.x_head[0].weight.grad, g_ref, rtol=1e-4, atol=1e-7)
