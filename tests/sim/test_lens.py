"""Radial distortion: the rendered image and the lane ground truth are distorted alike."""

import json

import numpy as np

from geometry.camera import PinholeCamera
from geometry.openlane import cam_from_openlane_cam
from sim.lens import Lens
from sim.recorder import SimulationRequest, simulate

CAM = PinholeCamera(300.0, 300.0, 240.0, 160.0, 480, 320)


def test_distorted_image_shows_each_point_where_lens_project_puts_it():
    lens = Lens(CAM, -0.2, 0.03)
    canvas = lens.canvas
    assert canvas.width > CAM.width and canvas.fx == CAM.fx
    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [rng.uniform(-6, 6, 300), rng.uniform(-3, 3, 300), rng.uniform(4, 9, 300)]
    )
    # A picture in which every canvas pixel stores its own coordinates.
    v, u = np.mgrid[0 : canvas.height, 0 : canvas.width].astype(np.float32)
    coords = np.dstack([u, v, np.zeros_like(u)])
    distorted = lens.distort_image(coords, nearest=True)
    uv_d, _ = lens.project(pts)
    inside = CAM.in_image(uv_d)
    assert inside.mean() > 0.8
    seen = distorted[uv_d[inside, 1].astype(int), uv_d[inside, 0].astype(int), :2]
    uv_pin, _ = canvas.project(pts[inside])
    assert np.abs(seen - np.floor(uv_pin)).max() <= 1.0  # within the nearest-neighbour pixel
    # Barrel distortion pulls points towards the centre.
    uv_plain, _ = CAM.project(pts[inside])
    centre = np.array([CAM.cx, CAM.cy])
    assert (
        np.linalg.norm(uv_d[inside] - centre, axis=1)
        <= np.linalg.norm(uv_plain - centre, axis=1) + 1e-9
    ).all()


def test_distorted_segment_records_its_lens(tmp_path):
    folder = simulate(
        SimulationRequest(out=tmp_path, seed=3, frames=3, workers=1, distortion=True)
    )[0]
    cal = json.loads((folder / "calibration.json").read_text())
    k1, k2 = cal["distortion"]
    assert k1 < 0
    cam = PinholeCamera.from_K(np.array(cal["intrinsic"]), cal["width"], cal["height"])
    lanes = json.loads((folder / "lanes" / "000002.json").read_text())["lane_lines"]
    lens = Lens(cam, k1, k2)
    shifted = 0.0
    for lane in lanes:
        vis = np.array(lane["visibility"]) > 0
        pts = cam_from_openlane_cam(np.array(lane["xyz"])[:, vis])
        np.testing.assert_allclose(lens.project(pts)[0], np.array(lane["uv"]).T, atol=1e-6)
        shifted = max(shifted, np.abs(cam.project(pts)[0] - np.array(lane["uv"]).T).max())
    assert shifted > 2.0  # the stored uv are the distorted ones
