"""Undistorting a frame puts every point back where the pinhole camera would see it: checked
against the simulator's own lens, which renders a pinhole image on a larger canvas and
resamples it."""

import numpy as np

from geometry.camera import PinholeCamera
from model.undistortion import undistort_image
from sim.lens import Lens

CAMERA = PinholeCamera(300.0, 300.0, 241.3, 158.7, 480, 320)
K1, K2 = -0.25, 0.03


def _dots(canvas: PinholeCamera, centres: np.ndarray) -> np.ndarray:
    """A canvas-sized grey image with a small bright blob at each pinhole pixel position."""
    v, u = np.mgrid[0 : canvas.height, 0 : canvas.width] + 0.5
    image = np.zeros((canvas.height, canvas.width))
    for cu, cv in centres:
        image += np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * 1.2**2))
    return np.clip(200 * image, 0, 255).astype(np.uint8)


def _centroid(image: np.ndarray, at: np.ndarray, reach: int = 5) -> np.ndarray:
    u0, v0 = int(at[0]), int(at[1])
    patch = image[v0 - reach : v0 + reach + 1, u0 - reach : u0 + reach + 1].astype(float)
    patch = np.clip(patch - 20, 0, None)
    vv, uu = np.mgrid[v0 - reach : v0 + reach + 1, u0 - reach : u0 + reach + 1] + 0.5
    return np.array([(patch * uu).sum(), (patch * vv).sum()]) / patch.sum()


def test_an_undistorted_frame_shows_each_point_where_the_pinhole_camera_would():
    lens = Lens(CAMERA, K1, K2)
    canvas = lens.canvas
    shift = np.array([canvas.cx - CAMERA.cx, canvas.cy - CAMERA.cy])
    # Pinhole positions in the video's pixels, out towards the corners.
    grid = np.array([(u, v) for u in (40, 120, 240, 360, 440) for v in (30, 100, 160, 250, 295)])
    distorted = lens.distort_image(_dots(canvas, grid + shift))
    fixed = undistort_image(distorted, CAMERA.K, (K1, K2))
    assert fixed.shape == distorted.shape
    found = np.array([_centroid(fixed, p) for p in grid])
    assert np.abs(found - grid).max() < 0.3
    # Without it the corners' points are pixels away: the test sees the lens.
    seen_at = lens.project(CAMERA.backproject(grid, np.ones(len(grid))))[0]
    moved = np.array([_centroid(distorted, p) for p in seen_at])
    assert np.abs(moved - grid).max() > 10


def test_a_pinhole_frame_is_left_as_it_is():
    image = np.random.default_rng(0).integers(0, 255, (32, 48, 3), dtype=np.uint8)
    assert undistort_image(image, CAMERA.K, (0.0, 0.0)) is image
