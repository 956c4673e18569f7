"""The torch ports agree with the numpy reference implementations in geometry/."""

import numpy as np
import torch

from geometry.camera import PinholeCamera
from geometry.transforms import se3, so3_exp, transform_points
from model.camera_ops import backproject, project, sample, se3_from_axis_angle, so3_from_axis_angle


def test_rotation_parity_with_geometry():
    rng = np.random.default_rng(0)
    aa = rng.normal(0, 1.0, (16, 3))
    ours = so3_from_axis_angle(torch.tensor(aa)).numpy()
    for a, R in zip(aa, ours, strict=True):
        np.testing.assert_allclose(R, so3_exp(a), atol=1e-10)


def test_backproject_and_project_parity_with_geometry():
    cam = PinholeCamera(300.0, 290.0, 161.0, 97.0, 320, 192)
    rng = np.random.default_rng(1)
    depth = rng.uniform(1, 50, (1, 1, 192, 320))
    aa, t = rng.normal(0, 0.05, 3), rng.normal(0, 1.0, 3)
    K = torch.tensor(cam.K)[None]
    pts = backproject(torch.tensor(depth), K)
    u, v = np.meshgrid(np.arange(320) + 0.5, np.arange(192) + 0.5)
    ref = cam.backproject(np.stack([u.ravel(), v.ravel()], 1), depth.ravel())
    np.testing.assert_allclose(pts[0].numpy().T, ref, atol=1e-9)
    T = se3_from_axis_angle(torch.tensor(aa)[None], torch.tensor(t)[None])
    uv, z = project(pts, K, T)
    ref_uv, ref_z = cam.project(transform_points(se3(so3_exp(aa), t), ref))
    np.testing.assert_allclose(uv[0].numpy(), ref_uv, atol=1e-6)
    np.testing.assert_allclose(z[0].numpy(), ref_z, atol=1e-9)


def test_sampling_at_pixel_centres_returns_the_pixels():
    img = torch.rand(1, 3, 8, 12, dtype=torch.float64)
    v, u = torch.meshgrid(torch.arange(8) + 0.5, torch.arange(12) + 0.5, indexing="ij")
    uv = torch.stack([u, v], -1)[None].double()
    torch.testing.assert_close(sample(img, uv), img)
