"""Both registered configs forward and backward, every weight learns, and a few steps on one
batch of simulator frames lower the loss; checkpoints resume."""

import dataclasses

import numpy as np
import pytest
import torch

from model.depth_net import DepthNet
from model.depth_trainer import export_weights, load_run, train
from model.depth_training import depth_config, self_supervised_loss
from model.pose_net import PoseNet
from model.segment_data import TripletDataset, load_segment


@pytest.fixture(scope="module")
def batch(simulated):
    seg = load_segment(simulated.folders[0], (160, 96))
    ds = TripletDataset([seg])
    assert len(ds) >= 20
    # GPS distances over 0.1 s at 5-25 m/s.
    d = np.array([ds[i]["distance_prev"].item() for i in range(len(ds))])
    assert (d > 0.3).all() and (d < 3.0).all()
    items = [ds[i] for i in (2, 9)]
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


@pytest.mark.parametrize("name", ["tiny", "paper"])
def test_every_parameter_gets_a_gradient(name, batch):
    torch.manual_seed(0)
    cfg = depth_config(name)
    # Stochastic depth drops whole blocks at random: off here, so every block takes part.
    depth_net = DepthNet(dataclasses.replace(cfg.depth, drop_path=0.0))
    pose_net = PoseNet(cfg.pose)
    loss = self_supervised_loss(depth_net, pose_net, batch, cfg)
    loss.total.backward()
    missing = [
        n
        for net in (depth_net, pose_net)
        for n, p in net.named_parameters()
        if p.grad is None or not torch.isfinite(p.grad).all() or p.grad.abs().sum() == 0
    ]
    assert missing == []
    assert torch.isfinite(loss.total)


def test_a_few_steps_reduce_the_loss_on_one_batch(batch):
    torch.manual_seed(0)
    cfg = depth_config("tiny")
    depth_net, pose_net = DepthNet(cfg.depth), PoseNet(cfg.pose)
    opt = torch.optim.Adam(list(depth_net.parameters()) + list(pose_net.parameters()), lr=1e-4)
    losses = []
    for _ in range(10):
        torch.manual_seed(1)  # the same auto-mask tie-breaking noise every step
        loss = self_supervised_loss(depth_net, pose_net, batch, cfg)
        opt.zero_grad()
        loss.total.backward()
        opt.step()
        losses.append(loss.total.item())
    assert losses[-1] < 0.92 * losses[0], losses


def test_training_checkpoints_and_resumes(simulated, tmp_path):
    out = tmp_path / "depth.pt"
    run = train(simulated.request.out, out, "tiny", epochs=1, batch_size=2, max_steps=2)
    assert run.step == 2 and out.exists()
    log = (tmp_path / "depth.pt.log.jsonl").read_text().splitlines()
    assert len(log) == 2 and '"photometric"' in log[0]
    resumed = train(
        simulated.request.out, out, "tiny", epochs=1, batch_size=2, resume=True, max_steps=3
    )
    assert resumed.step == 3
    again = load_run(out)
    for a, b in zip(resumed.depth_net.state_dict().values(), again.depth_net.state_dict().values()):
        torch.testing.assert_close(a, b)
    weights = tmp_path / "weights.pt"
    export_weights(resumed, weights)
    assert weights.stat().st_size < 0.6 * out.stat().st_size
    shipped = load_run(weights)
    for a, b in zip(resumed.pose_net.state_dict().values(), shipped.pose_net.state_dict().values()):
        torch.testing.assert_close(a, b)


def test_mirrored_samples_mirror_all_three_frames_alike(simulated):
    seg = load_segment(simulated.folders[0], (160, 96))
    plain, mirrored = TripletDataset([seg]), TripletDataset([seg], flip=True)
    torch.manual_seed(0)
    flips = []
    for i in range(12):
        a, b = plain[i], mirrored[i]
        flipped = torch.equal(b["target"], a["target"].flip(-1))
        assert flipped or torch.equal(b["target"], a["target"])
        for key in ("prev", "next"):
            assert torch.equal(b[key], a[key].flip(-1) if flipped else a[key])
        assert b["distance_prev"] == a["distance_prev"]
        flips.append(flipped)
    assert 0 < sum(flips) < len(flips)
