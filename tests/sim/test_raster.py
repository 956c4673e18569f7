import numpy as np

from geometry.camera import PinholeCamera
from sim.raster import rasterize

CAM = PinholeCamera(100.0, 100.0, 32.0, 24.0, 64, 48)


def _quad(z, half, shift=0.0):
    v = np.array(
        [
            [-half + shift, -half, z],
            [half + shift, -half, z],
            [half + shift, half, z],
            [-half + shift, half, z],
        ]
    )
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def test_square_covers_exactly_its_pixels_at_its_depth():
    v, t = _quad(10.0, 1.0)  # spans u, v in [22, 42) x [14, 34)
    f = rasterize(v, t, CAM)
    covered = f.tri >= 0
    assert covered.sum() == 20 * 20
    assert covered[14:34, 22:42].all()
    np.testing.assert_allclose(f.depth[covered], 10.0, rtol=1e-6)
    assert np.isinf(f.depth[~covered]).all()
    np.testing.assert_allclose(f.bary[covered].sum(axis=1), 1.0, atol=1e-5)


def test_nearer_triangle_wins_regardless_of_order():
    far_v, far_t = _quad(20.0, 3.0)
    near_v, near_t = _quad(5.0, 0.2, shift=0.0)
    for order in (0, 1):
        parts = [(far_v, far_t), (near_v, near_t)][:: 1 if order == 0 else -1]
        verts = np.concatenate([parts[0][0], parts[1][0]])
        tris = np.concatenate([parts[0][1], parts[1][1] + 4])
        f = rasterize(verts, tris, CAM)
        assert f.depth[24, 32] == np.float32(5.0)
        assert f.depth[24, 20] == np.float32(20.0)  # beside the near square
        assert np.isinf(f.depth[2, 2])


def test_perspective_correct_interpolation_on_a_slanted_plane():
    # The ground plane y = 1.5 (camera 1.5 m above it), from 2 m to 50 m ahead.
    v = np.array([[-5.0, 1.5, 2.0], [5.0, 1.5, 2.0], [5.0, 1.5, 50.0], [-5.0, 1.5, 50.0]])
    t = np.array([[0, 1, 2], [0, 2, 3]])
    f = rasterize(v, t, CAM)
    rows, cols = np.nonzero(f.tri >= 0)
    # Exact depth of the plane along each pixel ray: z = 1.5 * fy / (v - cy).
    expected = 1.5 * CAM.fy / (rows + 0.5 - CAM.cy)
    np.testing.assert_allclose(f.depth[rows, cols], expected, rtol=1e-4)
    # Interpolating the vertices' z with the weights gives the same depth.
    w = f.bary[rows, cols]
    z = np.where(f.tri[rows, cols, None] == 0, v[t[0]][:, 2], v[t[1]][:, 2])
    np.testing.assert_allclose((w * z).sum(axis=1), expected, rtol=1e-4)


def test_triangles_behind_the_camera_are_dropped():
    v = np.array([[-1.0, -1.0, -5.0], [1.0, -1.0, -5.0], [0.0, 1.0, -5.0]])
    f = rasterize(v, np.array([[0, 1, 2]]), CAM)
    assert (f.tri < 0).all()
