"""Sampling along anchors returns the feature at the pixel (or ground cell) the anchor point
projects to, pinned to ``geometry``'s projection."""

import numpy as np
import torch

from geometry.camera import PinholeCamera, mount_transform, project_with, projection_image_from_ego
from geometry.transforms import se3_inverse
from model.anchor_features import bev_features, front_view_features
from model.lane_anchors import ANCHOR_Y, anchor_set

W, H, STRIDE = 480, 320, 8
CAMERA = PinholeCamera(400.0, 400.0, 236.0, 165.0, W, H)
T_CAM_FROM_EGO = se3_inverse(
    mount_transform(1.6, np.radians(2.0), np.radians(0.5), np.radians(1.0))
)


def coordinate_map(h: int, w: int, cell_w: float, cell_h: float, x0=0.0, y0=0.0) -> torch.Tensor:
    """A (1, 2, h, w) map whose channels hold each cell centre's own coordinates."""
    f64 = torch.float64
    v, u = torch.meshgrid(
        torch.arange(h, dtype=f64) + 0.5, torch.arange(w, dtype=f64) + 0.5, indexing="ij"
    )
    return torch.stack([x0 + u * cell_w, y0 + v * cell_h]).double()[None]


def test_front_view_samples_are_the_features_at_the_projected_pixels():
    anchors = anchor_set()
    x, z = anchors.points()
    feat = coordinate_map(H // STRIDE, W // STRIDE, STRIDE, STRIDE)
    got = front_view_features(
        feat,
        torch.from_numpy(x),
        torch.from_numpy(ANCHOR_Y),
        torch.from_numpy(z),
        torch.from_numpy(CAMERA.K)[None],
        torch.from_numpy(T_CAM_FROM_EGO)[None],
        (W, H),
    )[0].numpy()
    P = projection_image_from_ego(CAMERA.K, T_CAM_FROM_EGO)
    pts = np.stack([x, np.broadcast_to(ANCHOR_Y, x.shape), z], -1).reshape(-1, 3)
    uv, _ = project_with(P, pts)
    uv = uv.reshape(*x.shape, 2)
    # Inside the map (half a cell from its edges, where bilinear sampling is exact for a
    # linear map) the sample is the projected pixel; well outside it is zero.
    half = STRIDE / 2
    inside = (
        (uv[..., 0] > half)
        & (uv[..., 0] < W - half)
        & (uv[..., 1] > half)
        & (uv[..., 1] < H - half)
    )
    assert inside.sum() > 1000
    assert np.allclose(got[inside], uv[inside], atol=1e-6)
    outside = (uv[..., 0] < -STRIDE) | (uv[..., 0] > W + STRIDE) | (uv[..., 1] > H + STRIDE)
    assert outside.any() and np.allclose(got[outside], 0.0)


def test_points_behind_the_camera_read_zero():
    feat = torch.ones(1, 3, 40, 60, dtype=torch.float64)
    x = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    y = torch.tensor([-5.0, 20.0], dtype=torch.float64)  # behind, ahead
    got = front_view_features(
        feat,
        x,
        y,
        torch.zeros_like(x),
        torch.from_numpy(CAMERA.K)[None],
        torch.from_numpy(T_CAM_FROM_EGO)[None],
        (W, H),
    )
    assert got[0, 0, 0].abs().sum() == 0 and torch.allclose(got[0, 0, 1], torch.ones(3).double())


def test_bev_samples_are_the_cells_under_the_anchor_points():
    x_range, y_range, nx, ny = (-20.0, 20.0), (0.0, 80.0), 100, 200
    bev = coordinate_map(ny, nx, 40.0 / nx, 80.0 / ny, x0=-20.0, y0=0.0)
    x = torch.tensor([[-3.3, 0.0, 7.1]], dtype=torch.float64)
    y = torch.tensor([12.5, 40.0, 66.6], dtype=torch.float64)
    got = bev_features(bev, x, y, x_range, y_range)[0, 0]
    assert torch.allclose(got, torch.stack([x[0], y], 1), atol=1e-9)
    far = bev_features(
        bev, torch.tensor([[35.0]]).double(), torch.tensor([10.0]).double(), x_range, y_range
    )
    assert far.abs().sum() == 0
