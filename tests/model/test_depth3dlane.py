"""Depth3DLane's lane network: size of the paper's config, gradients to every parameter of the
CPU configs, and a few steps overfitting one batch."""

import numpy as np
import pytest
import torch

from model.depth3dlane import Depth3DLane, lane_net_config
from model.lane_anchors import ANCHOR_Y
from model.lane_loss import lane_loss
from model.lane_offset_field import offset_field_loss
from model.lane_targets import lane_targets

PAPER_PARAMETERS = 26.9e6  # the paper's Table I


def batch(cfg, n=2):
    torch.manual_seed(0)
    W, H = cfg.size
    K = torch.tensor([[0.8 * W, 0, W / 2], [0, 0.8 * W, H / 2], [0, 0, 1.0]]).expand(n, 3, 3)
    T = torch.eye(4).repeat(n, 1, 1)
    T[:, :3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # level camera
    T[:, 1, 3] = 1.5  # 1.5 m above the ego origin
    image = torch.rand(n, 3, H, W)
    depth = torch.rand(n, 1, H, W) * 30 + 2
    ys = np.linspace(5, 60, 20)
    lanes = [np.stack([x + 0 * ys, ys, 0 * ys], 1) for x in (-1.8, 1.8)]
    targets = [lane_targets(lanes, [2, 1], ANCHOR_Y) for _ in range(n)]
    return (image, depth, K, T), targets


def test_the_paper_config_is_about_the_papers_size():
    n = Depth3DLane(lane_net_config("paper")).trainable_parameters()
    assert abs(n - PAPER_PARAMETERS) / PAPER_PARAMETERS < 0.15, n


@pytest.mark.parametrize("name", ["tiny", "tiny_no_bev"])
def test_every_parameter_gets_a_gradient(name):
    # Seeded: an L1 term's gradient on a bias is (cells above - cells below) / cells, which
    # an unlucky start can balance exactly on this left-right symmetric scene (it did once,
    # for the offset head's bias).
    torch.manual_seed(1)
    net = Depth3DLane(lane_net_config(name))
    inputs, targets = batch(net.config)
    out = net(*inputs)
    loss = lane_loss(out, net.anchor_x, net.anchor_z, targets, torch.Generator()).total
    if net.config.offset_aux:  # the training-only head learns from the offset field
        loss = loss + offset_field_loss(out.fv_offset, *inputs[2:], targets, ANCHOR_Y, 8)
    loss.backward()
    missing = [n for n, p in net.named_parameters() if p.grad is None or not p.grad.abs().sum()]
    assert missing == []
    assert hasattr(net, "pillars") == (name == "tiny")


def test_a_few_steps_overfit_one_batch():
    net = Depth3DLane(lane_net_config("tiny"))
    inputs, targets = batch(net.config)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    losses = []
    for _ in range(12):
        loss = lane_loss(
            net(*inputs), net.anchor_x, net.anchor_z, targets, torch.Generator().manual_seed(0)
        )
        opt.zero_grad()
        loss.total.backward()
        opt.step()
        losses.append(float(loss.total.detach()))
    assert losses[-1] < 0.5 * losses[0], losses
