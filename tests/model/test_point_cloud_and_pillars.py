"""The bird's-eye-view pathway's input: back-projecting a known depth gives the known points,
and pillars pool exactly the points that fall in them."""

import numpy as np
import torch

from geometry.camera import PinholeCamera, mount_transform
from model.pillars import PillarFeatureNet, PillarGrid
from model.point_cloud import ego_point_cloud

CAMERA = PinholeCamera(200.0, 200.0, 80.0, 48.0, 160, 96)
T_EGO_FROM_CAM = mount_transform(1.5, np.radians(3.0), np.radians(1.0), 0.0)


def test_a_flat_road_depth_back_projects_onto_the_ground():
    # Depth of the road z = 0 along every pixel ray (rays above the horizon: far away).
    rays_ego = CAMERA.rays() @ T_EGO_FROM_CAM[:3, :3].T  # (H, W, 3), z-depth 1 in the camera
    height = T_EGO_FROM_CAM[2, 3]
    down = rays_ego[..., 2] < -1e-3
    depth = np.where(down, height / -np.where(down, rays_ego[..., 2], -1.0), 50.0)
    image = torch.rand(1, 3, CAMERA.height, CAMERA.width, dtype=torch.float64)
    cloud = ego_point_cloud(
        image,
        torch.from_numpy(depth)[None, None],
        torch.from_numpy(CAMERA.K)[None],
        torch.from_numpy(T_EGO_FROM_CAM)[None],
    )[0].numpy()
    assert cloud.shape == (CAMERA.height * CAMERA.width, 8)
    on_road = down.reshape(-1)
    assert np.abs(cloud[on_road, 2]).max() < 1e-9
    # One pixel by hand: row 80, column 30.
    i = 80 * CAMERA.width + 30
    expected = T_EGO_FROM_CAM[:3, 3] + rays_ego[80, 30] * depth[80, 30]
    assert np.allclose(cloud[i, :3], expected)
    assert np.allclose(cloud[i, 3:6], image[0, :, 80, 30].numpy())
    assert np.allclose(cloud[i, 6:], [30.5 / CAMERA.width, 80.5 / CAMERA.height])


def test_pillars_max_pool_the_points_in_each_cell():
    grid = PillarGrid((-2.0, 2.0), (0.0, 4.0), (-1.0, 3.0), 1.0)
    net = PillarFeatureNet(grid, in_features=4, channels=6).eval()
    pts = torch.tensor(
        [
            [
                [-1.5, 0.5, 0.0, 1.0],
                [-1.2, 0.7, 0.2, 2.0],
                [1.5, 3.5, 0.1, 0.5],
                [5.0, 1.0, 0.0, 9.0],
            ]
        ],
        dtype=torch.float32,
    )  # two points in cell (row 0, col 0), one in (3, 3), one outside the grid
    canvas = net(pts)
    assert canvas.shape == (1, 6, 4, 4)
    others = torch.ones(4, 4, dtype=torch.bool)
    others[0, 0] = others[3, 3] = False
    assert canvas[0][:, others].abs().sum() == 0
    # Cell (0, 0) by hand: decorate both points, apply the layers, take the maximum.
    a, b = pts[0, 0], pts[0, 1]
    mean = (a[:3] + b[:3]) / 2
    centre = torch.tensor([-1.5, 0.5])
    dec = torch.stack([torch.cat([p, p[:3] - mean, p[:2] - centre]) for p in (a, b)])
    with torch.no_grad():
        expected = torch.relu(net.norm(net.linear(dec))).max(0).values
    assert torch.allclose(canvas[0, :, 0, 0], expected, atol=1e-6)
    c = pts[0, 2]
    alone = torch.cat([c, torch.zeros(3), c[:2] - torch.tensor([1.5, 3.5])])
    with torch.no_grad():
        assert torch.allclose(canvas[0, :, 3, 3], torch.relu(net.norm(net.linear(alone[None])))[0])


def test_pillar_features_get_gradients():
    grid = PillarGrid((-2.0, 2.0), (0.0, 4.0), (-1.0, 3.0), 0.5)
    net = PillarFeatureNet(grid, in_features=8, channels=4)
    pts = torch.rand(2, 200, 8) * torch.tensor([4.0, 4.0, 1.0, 1, 1, 1, 1, 1]) - torch.tensor(
        [2.0, 0, 0, 0, 0, 0, 0, 0]
    )
    net(pts).sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in net.parameters())
