"""Lane samples from OpenLane's layout and the simulator's: each sample's camera projects its
ego-frame lanes onto the annotated pixels, at the network's size."""

import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from geometry.camera import project_with, projection_image_from_ego
from model.depth_net import DepthNet, metric_depth
from model.depth_training import depth_config
from model.lane_data import LaneDataset, collate, openlane_samples, simulator_samples

EXAMPLE = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "openlane-example"


def annotated_pixels(annotation: Path) -> list[np.ndarray]:
    return [
        np.asarray(ln["uv"], dtype=float).T
        for ln in json.loads(annotation.read_text())["lane_lines"]
    ]


def assert_lanes_project_onto(sample, pixels, scale):
    P = projection_image_from_ego(sample.K, sample.T_cam_from_ego)
    for lane, uv in zip(sample.lanes, pixels):
        projected, _ = project_with(P, lane)
        assert np.abs(projected - uv * scale).max() < 0.05


def test_openlane_samples_project_their_lanes_onto_the_annotated_pixels():
    samples = openlane_samples(EXAMPLE / "images", EXAMPLE / "annotations", (480, 320))
    assert len(samples) == 2 and samples[0].image.shape == (320, 480, 3)
    ann = sorted((EXAMPLE / "annotations").rglob("*.json"))[0]
    assert_lanes_project_onto(samples[0], annotated_pixels(ann), 480 / 1920)


def test_simulator_samples_and_the_dataset_tensors(simulated):
    samples = simulator_samples(simulated.request.out, (256, 160), every=10)
    first = simulated.folders[0]
    assert samples[0].name == f"{first.name}/000000"
    assert_lanes_project_onto(
        samples[0],
        annotated_pixels(first / "lanes" / "000000.json"),
        np.array([256 / 480, 160 / 320]),
    )
    depth_net = DepthNet(depth_config("tiny").depth)
    data = LaneDataset(samples[:3], depth_net)
    inputs, targets = collate([data[0], data[1]])
    assert inputs["image"].shape == (2, 3, 160, 256) and inputs["depth"].shape == (2, 1, 160, 256)
    assert (inputs["depth"] > 0).all() and len(targets) == 2 and targets[0].x.shape[1] == 20
    assert torch.equal(inputs["K"][0], torch.tensor(samples[0].K, dtype=torch.float32))


def test_depth_runs_at_the_depth_networks_own_size():
    torch.manual_seed(0)
    net = DepthNet(depth_config("tiny").depth).eval()
    image = torch.rand(1, 3, 256, 384)
    with torch.no_grad():
        depth = metric_depth(net, image, (256, 160))
        small = F.interpolate(image, size=(160, 256), mode="area")
        direct = metric_depth(net, small, (256, 160))
    assert depth.shape == (1, 1, 256, 384)
    up = F.interpolate(direct, size=(256, 384), mode="bilinear", align_corners=False)
    assert torch.allclose(depth, up)
    # run at the image's size instead, the network sees other scales and answers otherwise
    with torch.no_grad():
        assert not torch.allclose(depth, metric_depth(net, image, (384, 256)), atol=1e-3)
