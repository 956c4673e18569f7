"""Our OpenLane conversions against the real annotations of ../shared/data/openlane-example."""

import json

import numpy as np
import pytest

from geometry.camera import PinholeCamera
from geometry.openlane import (
    cam_from_openlane_cam,
    ego_from_openlane_extrinsic,
    lane_to_ego,
    openlane_cam_from_cam,
    openlane_extrinsic_from_ego,
)
from geometry.polyline import resample_at_y


def _frames(shared_data):
    root = shared_data / "openlane-example"
    for path in sorted((root / "annotations").glob("*/*.json")):
        gt = json.loads(path.read_text())
        pred = json.loads((root / "results" / path.parent.name / path.name).read_text())
        yield gt, pred


def test_visible_xyz_project_onto_uv(shared_data):
    checked = 0
    for gt, _ in _frames(shared_data):
        cam = PinholeCamera.from_K(np.array(gt["intrinsic"]), 1920, 1280)
        for lane in gt["lane_lines"]:
            vis = np.array(lane["visibility"]) > 0
            uv, _ = cam.project(cam_from_openlane_cam(np.array(lane["xyz"])[:, vis]))
            err = np.abs(uv - np.array(lane["uv"]).T).max()
            assert err < 0.5, err
            checked += vis.sum()
    assert checked > 1000


def _evaluator_conversion(xyz, extrinsic):
    """The official evaluator's steps, written out literally as an independent check."""
    E = np.array(extrinsic, dtype=float)
    R_vg = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], dtype=float)
    R_gc = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float)
    E[:3, :3] = np.linalg.inv(R_vg) @ E[:3, :3] @ R_vg @ R_gc
    E[0:2, 3] = 0.0
    M = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float)
    pts = np.vstack([np.array(xyz), np.ones((1, np.shape(xyz)[1]))])
    return (E @ np.linalg.inv(M) @ pts)[:3].T


def test_lane_to_ego_matches_the_evaluator(shared_data):
    for gt, _ in _frames(shared_data):
        for lane in gt["lane_lines"]:
            ours = lane_to_ego(lane["xyz"], gt["extrinsic"])
            np.testing.assert_allclose(
                ours, _evaluator_conversion(lane["xyz"], gt["extrinsic"]), atol=1e-9
            )
            assert np.median(ours[:, 1]) > 0  # ahead of the car
        T = ego_from_openlane_extrinsic(gt["extrinsic"])
        assert T[2, 3] == pytest.approx(2.1153, abs=1e-3)  # the stated camera height


def test_example_predictions_lie_on_converted_ground_truth(shared_data):
    """The evaluator's example results are ground-frame lanes near the GT: every predicted lane
    should have a converted GT lane within a metre or so near the car."""
    ys = np.arange(5.0, 30.0)
    for gt, pred in _frames(shared_data):
        gts = []
        for lane in gt["lane_lines"]:
            vis = np.array(lane["visibility"]) > 0
            pts = lane_to_ego(np.array(lane["xyz"])[:, vis], gt["extrinsic"])
            if len(pts) > 2:
                gts.append(resample_at_y(pts, ys))
        close = 0
        for lane in pred["lane_lines"]:
            p = resample_at_y(np.array(lane["xyz"]), ys)
            best = min(
                np.abs(p.x - g.x)[p.visible & g.visible].mean()
                for g in gts
                if (p.visible & g.visible).sum() > 3
            )
            close += best < 1.0
        assert close >= 0.6 * len(pred["lane_lines"])


def test_extrinsic_round_trip():
    from geometry.camera import mount_transform

    T = mount_transform(1.6, np.radians(2.0), np.radians(-0.5), np.radians(1.5))
    E = openlane_extrinsic_from_ego(T, forward_offset=1.4)
    assert E[0, 3] == 1.4
    np.testing.assert_allclose(ego_from_openlane_extrinsic(E), T, atol=1e-12)
    pts = np.array([[1.0, -0.2, 7.0], [3.0, 1.0, 20.0]])
    np.testing.assert_allclose(cam_from_openlane_cam(openlane_cam_from_cam(pts)), pts)
